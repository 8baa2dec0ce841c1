"""The separator: causal over steps, same result online, class-weighted loss."""

from __future__ import annotations

import numpy as np
import torch

from slhsp.models.separator import Separator, inverse_frequency_weights
from tests.models.helpers import CONFIG, SPACE, SPEC, VOCAB, step_batch


def _logits(model: Separator, batch: dict[str, torch.Tensor]) -> torch.Tensor:
    return model(
        batch["observations"], batch["actions"], batch["arguments"], batch["step_valid"],
        batch["goal"], batch["goal_mask"],
    )  # fmt: skip


def test_online_steps_with_cache_match_the_offline_pass() -> None:
    torch.manual_seed(0)
    model = Separator(SPEC, SPACE, VOCAB, CONFIG).eval()
    batch = step_batch()
    full = _logits(model, batch)
    caches = model.start(batch["goal"], batch["goal_mask"])
    ones = torch.ones(3, 1, dtype=torch.bool)
    online = []
    for t in range(7):
        step = slice(t, t + 1)
        obs, actions, args = (batch[k][:, step] for k in ("observations", "actions", "arguments"))
        online.append(model.extend(obs, actions, args, torch.full((3, 1), t), ones, caches))
    online = torch.cat(online, dim=1)
    valid = batch["step_valid"]
    assert torch.allclose(full[valid], online[valid], atol=1e-5)


def test_step_t_does_not_see_later_steps_but_sees_the_goal() -> None:
    torch.manual_seed(1)
    model = Separator(SPEC, SPACE, VOCAB, CONFIG).eval()
    batch = step_batch()
    base = _logits(model, batch)
    later = dict(batch, actions=batch["actions"].clone())
    later["actions"][:, 4:] = (later["actions"][:, 4:] + 1) % 4
    assert torch.allclose(base[:, :4], _logits(model, later)[:, :4], atol=1e-6)
    other_goal = dict(batch, goal=(batch["goal"] + 1) % VOCAB)
    assert not torch.allclose(base[0], _logits(model, other_goal)[0])


def test_inverse_frequency_weights_balance_the_classes() -> None:
    weights = inverse_frequency_weights([np.array([0, 0, 0, 1]), np.array([0, 0, 0, 1])])
    assert torch.allclose(weights, torch.tensor([8 / 12, 8 / 4]))
    assert torch.equal(inverse_frequency_weights([np.zeros(3)]), torch.ones(2))


def test_loss_sums_weighted_steps_and_counts_only_real_ones() -> None:
    model = Separator(SPEC, SPACE, VOCAB, CONFIG)
    model.class_weights.copy_(torch.tensor([1.0, 3.0]))
    batch = step_batch()
    logits = torch.zeros(3, 7, requires_grad=True)
    out = model.loss(logits, batch["labels"], batch["step_valid"])
    labels = batch["labels"][batch["step_valid"]]
    expected = np.log(2) * float((labels == 0).sum() + 3 * (labels == 1).sum())
    assert abs(out.total.item() - expected) < 1e-4 and int(out.count) == 15
    out.total.backward()
    assert logits.grad is not None and float(logits.grad[2, 5]) == 0.0  # padding gets no grad


def test_training_fits_a_tiny_batch() -> None:
    torch.manual_seed(2)
    model = Separator(SPEC, SPACE, VOCAB, CONFIG)
    batch = step_batch()
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-2)
    for _ in range(150):  # 60 left one step at the boundary, on one thread count but not another
        out = model.loss(_logits(model, batch), batch["labels"], batch["step_valid"])
        optimizer.zero_grad()
        (out.total / out.count).backward()
        optimizer.step()
    predicted = _logits(model, batch) > 0
    valid = batch["step_valid"]
    assert bool((predicted[valid] == (batch["labels"][valid] > 0)).all())
