"""The skill prior: a Gaussian from the instruction alone, trained by KL(q || p)."""

from __future__ import annotations

import torch

from slhsp.models.prior import SkillPrior
from tests.models.helpers import CONFIG, VOCAB, step_batch


def test_prior_depends_on_the_instruction_and_ignores_padding() -> None:
    torch.manual_seed(0)
    prior = SkillPrior(VOCAB, CONFIG).eval()
    batch = step_batch()
    text, mask = batch["goal"], batch["goal_mask"]
    base = prior(text, mask)
    assert base.mean.shape == (3, CONFIG.z_dim) and bool((base.stddev > 0).all())
    padded = text.clone()
    padded[2, 3:] = 7  # behind the mask of instruction 2 (two tokens)
    assert torch.allclose(base.mean, prior(padded, mask).mean, atol=1e-6)
    assert not torch.allclose(base.mean[0], prior((text + 1) % VOCAB, mask).mean[0])


def test_kl_loss_is_zero_at_the_target_and_trains_towards_it() -> None:
    torch.manual_seed(1)
    prior = SkillPrior(VOCAB, CONFIG)
    batch = step_batch()
    text, mask = batch["goal"], batch["goal_mask"]
    p = prior(text, mask)
    at_target = prior.loss(p, p.mean.detach(), p.stddev.detach())
    assert at_target.total.item() < 1e-6 and at_target.count == 3.0
    mean, std = torch.randn(3, CONFIG.z_dim), torch.rand(3, CONFIG.z_dim) + 0.2
    optimizer = torch.optim.AdamW(prior.parameters(), lr=1e-2)
    first = None
    for _ in range(60):
        out = prior.loss(prior(text, mask), mean, std)
        first = first if first is not None else out.total.item()
        optimizer.zero_grad()
        out.total.backward()
        optimizer.step()
    assert out.total.item() < 0.1 * first
