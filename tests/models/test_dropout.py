"""The CPU dropout kernel: its rate and scale, its seeding, its gradient, and models switched to it
computing what they computed before wherever dropout does not act."""

import copy

import pytest
import torch
import torch.nn.functional as F
from torch import nn
from transformers import T5Config, T5ForConditionalGeneration

from slhsp.models import dropout as fast
from slhsp.models.blocks import Attention, Transformer
from slhsp.models.dropout import Dropout, attention, dropout, use_fast_dropout


@pytest.mark.parametrize("p", [0.1, 0.5])
def test_drops_at_the_rate_and_keeps_the_mean(p):
    torch.manual_seed(0)
    out = dropout(torch.ones(1_000_003), p)
    kept = out[out != 0]
    assert (out == 0).float().mean().item() == pytest.approx(p, abs=0.003)
    assert out.mean().item() == pytest.approx(1.0, abs=0.01)
    keep = round((1 - p) * fast.LEVELS) / fast.LEVELS  # the exact keep probability
    assert torch.allclose(kept, torch.full_like(kept, 1 / keep))


def test_identity_in_eval_or_without_rate_and_all_dropped_at_one():
    x = torch.randn(4, 5)
    assert dropout(x, 0.3, training=False) is x
    assert dropout(x, 0.0) is x
    assert torch.equal(dropout(x, 1.0), torch.zeros_like(x))  # (torch's own dropout)


def test_masks_follow_the_seed_and_differ_between_calls():
    x = torch.ones(64, 33)
    torch.manual_seed(3)
    first, second = dropout(x, 0.2), dropout(x, 0.2)
    torch.manual_seed(3)
    assert torch.equal(dropout(x, 0.2), first)
    assert not torch.equal(first, second)


def test_gradient_is_the_mask_times_the_scale():
    torch.manual_seed(1)
    x = torch.randn(8, 16, requires_grad=True)
    out = dropout(x, 0.25)
    out.sum().backward()
    scale = fast.LEVELS / round(0.75 * fast.LEVELS)
    assert torch.allclose(x.grad, (out != 0).float() * scale)


def test_module_drops_in_training_only():
    layer = Dropout(0.5)
    x = torch.ones(1000)
    assert (layer(x) == 0).any()
    assert torch.equal(layer.eval()(x), x)
    with pytest.raises(ValueError, match="in \\[0, 1\\]"):
        Dropout(1.5)


@pytest.mark.parametrize("additive", [False, True])
def test_attention_without_dropout_is_scaled_dot_product_attention(additive):
    torch.manual_seed(2)
    q, k, v = torch.randn(2, 3, 5, 8), torch.randn(2, 3, 7, 8), torch.randn(2, 3, 7, 8)
    mask = torch.rand(2, 1, 5, 7) > 0.3
    mask[..., 0] = True  # every query may attend somewhere
    if additive:
        mask = torch.zeros(mask.shape).masked_fill(~mask, float("-inf"))
    expected = F.scaled_dot_product_attention(q, k, v, attn_mask=mask)
    assert torch.allclose(attention(q, k, v, mask, 0.0), expected, atol=1e-6)


def _no_dropout(monkeypatch):
    """Make the fast kernel's masks keep everything: the switched model's training forward
    must then equal the original's eval forward (masks, biases and scales unchanged)."""
    monkeypatch.setattr(fast, "dropout", lambda x, p, training=True: x)


def test_switched_transformer_computes_the_same(monkeypatch):
    torch.manual_seed(4)
    model = Transformer(d_model=16, n_layers=2, n_heads=2, d_ff=32, dropout=0.3, cross=True)
    switched = use_fast_dropout(copy.deepcopy(model))
    assert not any(type(m) is nn.Dropout for m in switched.modules())
    assert all(m.fast_dropout for m in switched.modules() if isinstance(m, Attention))
    x, memory = torch.randn(2, 6, 16), torch.randn(2, 4, 16)
    mask = torch.ones(6, 6, dtype=torch.bool).tril()[None]
    memory_mask = torch.tensor([[True] * 4, [True, True, False, False]])[:, None, :]
    expected = model.eval()(x, mask, memory=memory, memory_mask=memory_mask)
    _no_dropout(monkeypatch)
    got = switched.train()(x, mask, memory=memory, memory_mask=memory_mask)
    assert torch.allclose(got, expected, atol=1e-5)


def test_switched_t5_computes_the_same(monkeypatch):
    torch.manual_seed(5)
    t5 = T5ForConditionalGeneration(
        T5Config(
            vocab_size=50, d_model=16, d_kv=4, num_heads=4, d_ff=32, num_layers=2,
            dropout_rate=0.3, decoder_start_token_id=0, pad_token_id=0,
        )
    )  # fmt: skip
    switched = use_fast_dropout(copy.deepcopy(t5))
    assert not any(type(m) is nn.Dropout for m in switched.modules())
    inputs = {
        "input_ids": torch.randint(1, 50, (2, 7)),
        "attention_mask": torch.tensor([[1] * 7, [1] * 4 + [0] * 3]),
        "decoder_input_ids": torch.randint(1, 50, (2, 5)),
    }
    expected = t5.eval()(**inputs).logits
    assert torch.equal(switched.eval()(**inputs).logits, expected)  # inference: SDPA as before
    _no_dropout(monkeypatch)
    got = switched.train()(**inputs).logits
    assert torch.allclose(got, expected, atol=1e-5)
