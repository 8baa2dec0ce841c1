"""Dropout for CPU training whose mask costs a quarter of a 64-bit random draw per element.

torch's CPU dropout draws one Bernoulli sample per element, which took a quarter of a
describer training step (``benchmarks/train_throughput.py``). Here each 64-bit draw of the
default generator gives four 15-bit numbers; an element is dropped when its number is at or
above ``round((1 - p) * 32768)``, so ``p`` is met to within 1/65536 and the kept elements are
scaled by the exact inverse of their keep probability (the mean is unchanged; for a bfloat16
input, under ``trainer.precision: bf16``, by bfloat16's nearest value to it, within 0.4 %).
The draws come from torch's seeded generator, so a run is as reproducible as with torch's
dropout. Off the CPU (CUDA has a fast dropout of its own) torch's dropout is used.

:func:`use_fast_dropout` switches a model over in place for training: its ``nn.Dropout``
modules, the attention-weight dropout of :class:`slhsp.models.blocks.Attention`, and the
attention of a Hugging Face model (the describer's T5) through an attention function
registered with ``transformers.AttentionInterface``. At inference dropout is off, so a switched
model computes exactly what the original does.
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn

LEVELS = 1 << 15
"""Resolution of the keep probability: 15 bits of a random draw per element."""

HF_ATTENTION = "slhsp_fast_dropout"
"""The name :func:`use_fast_dropout` registers its Hugging Face attention function under."""


def dropout(x: Tensor, p: float, training: bool = True) -> Tensor:
    """``x`` with each element zeroed with probability ``p`` and the rest scaled by the inverse
    of their keep probability (identity when not ``training`` or ``p`` is 0)."""
    if not training or p == 0.0:
        return x
    keep = round((1.0 - p) * LEVELS)
    if x.device.type != "cpu" or not 0 < keep < LEVELS:
        return F.dropout(x, p, training)
    count = x.numel()
    draws = torch.empty((count + 3) // 4, dtype=torch.int64).random_()
    kept = (draws.view(torch.int16)[:count] & (LEVELS - 1)) < keep
    # one product forward and one backward (a masked fill and a product each before session
    # 23: the same float32 values, x2.6 faster); the scaled mask is in x's dtype
    return x * kept.view(x.shape).to(x.dtype).mul_(LEVELS / keep)


class Dropout(nn.Module):
    """``nn.Dropout`` with :func:`dropout`'s mask."""

    def __init__(self, p: float) -> None:
        super().__init__()
        if not 0.0 <= p <= 1.0:
            raise ValueError(f"dropout probability must be in [0, 1], got {p}")
        self.p = p

    def forward(self, x: Tensor) -> Tensor:
        """:func:`dropout` of ``x`` in training mode, ``x`` in eval mode."""
        return dropout(x, self.p, self.training)

    def extra_repr(self) -> str:
        return f"p={self.p}"


def attention(
    q: Tensor, k: Tensor, v: Tensor, mask: Tensor | None, p: float, scale: float | None = None
) -> Tensor:
    """Scaled dot-product attention with :func:`dropout` on its weights.

    ``mask`` is boolean (True: may attend) or additive, broadcastable to [..., Tq, Tk];
    ``scale`` defaults to 1/sqrt(head width), as in ``F.scaled_dot_product_attention``.
    """
    # q: [..., Tq, Dh]; k, v: [..., Tk, Dh] -> [..., Tq, Dh]
    scores = q @ k.transpose(-2, -1) * (q.shape[-1] ** -0.5 if scale is None else scale)
    if mask is not None:
        scores = (
            scores.masked_fill(~mask, torch.finfo(scores.dtype).min)
            if mask.dtype == torch.bool
            else scores + mask
        )
    return dropout(scores.softmax(dim=-1), p) @ v


def _hf_attention(
    module: nn.Module,
    query: Tensor,
    key: Tensor,
    value: Tensor,
    attention_mask: Tensor | None,
    dropout: float = 0.0,
    scaling: float | None = None,
    is_causal: bool | None = None,
    position_bias: Tensor | None = None,
    **kwargs: Any,
) -> tuple[Tensor, None]:
    """A Hugging Face attention function: transformers' SDPA one, except in training with
    dropout on the CPU with a position bias (the T5's, which folds the masks into it), where
    the weights get :func:`dropout` (same masks, bias and scale)."""
    from transformers.integrations.sdpa_attention import (
        create_position_bias_mask,
        sdpa_attention_forward,
    )

    if not (
        module.training and dropout > 0 and query.device.type == "cpu" and position_bias is not None
    ):
        return sdpa_attention_forward(
            module, query, key, value, attention_mask, dropout=dropout, scaling=scaling,
            is_causal=is_causal, position_bias=position_bias, **kwargs,
        )  # fmt: skip
    causal = is_causal if is_causal is not None else getattr(module, "is_causal", True)
    causal = query.shape[2] > 1 and attention_mask is None and causal
    mask = create_position_bias_mask(position_bias, attention_mask, causal, query, key)
    output = attention(query, key, value, mask, dropout, scaling)
    return output.transpose(1, 2).contiguous(), None


def use_fast_dropout(model: nn.Module) -> nn.Module:
    """Switch ``model``'s training dropout to :func:`dropout`, in place; returns ``model``."""
    modules = list(model.modules())
    for parent in modules:
        for name, child in parent.named_children():
            if type(child) is nn.Dropout:
                setattr(parent, name, Dropout(child.p))
        if hasattr(parent, "fast_dropout"):  # slhsp.models.blocks.Attention
            parent.fast_dropout = True
    hugging_face = [m for m in modules if hasattr(m, "set_attn_implementation")]
    if hugging_face:
        from transformers import AttentionInterface, AttentionMaskInterface
        from transformers.masking_utils import sdpa_mask

        AttentionInterface.register(HF_ATTENTION, _hf_attention)
        AttentionMaskInterface.register(HF_ATTENTION, sdpa_mask)
        hugging_face[0].set_attn_implementation(HF_ATTENTION)  # (its submodels follow)
    return model
