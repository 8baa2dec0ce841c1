"""The skill prior: a Gaussian from the instruction (and, beyond the paper, the observation at
the subtask's start), trained by KL(q || p)."""

from __future__ import annotations

import pytest
import torch

from slhsp.models.prior import SkillPrior
from tests.models.helpers import CONFIG, SPEC, VOCAB, step_batch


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


def test_observation_prior_reads_the_start_observation_and_requires_it() -> None:
    torch.manual_seed(2)
    prior = SkillPrior(VOCAB, CONFIG, SPEC).eval()
    assert prior.reads_observation and not SkillPrior(VOCAB, CONFIG).reads_observation
    batch = step_batch()
    text, mask = batch["goal"], batch["goal_mask"]
    start = batch["observations"][:, 0]
    base = prior(text, mask, start)
    assert base.mean.shape == (3, CONFIG.z_dim)
    moved = prior(text, mask, (start + 1) % 3)
    assert not torch.allclose(base.mean, moved.mean)
    # the same observation and text give the same skill in any batch
    assert torch.allclose(prior(text[:1], mask[:1], start[:1]).mean, base.mean[:1], atol=1e-5)
    with pytest.raises(ValueError, match="observation"):
        prior(text, mask)


def test_observation_prior_is_trained_by_the_same_kl() -> None:
    torch.manual_seed(3)
    prior = SkillPrior(VOCAB, CONFIG, SPEC)
    batch = step_batch()
    text, mask = batch["goal"], batch["goal_mask"]
    # two skills for one text, told apart only by where they start
    text = text[:1].expand(2, -1)
    mask = mask[:1].expand(2, -1)
    start = batch["observations"][:2, 0]
    mean = torch.stack([torch.ones(CONFIG.z_dim), -torch.ones(CONFIG.z_dim)])
    std = torch.full((2, CONFIG.z_dim), 0.3)
    optimizer = torch.optim.AdamW(prior.parameters(), lr=1e-2)
    for _ in range(150):
        out = prior.loss(prior(text, mask, start), mean, std)
        optimizer.zero_grad()
        out.total.backward()
        optimizer.step()
    fitted = prior.eval()(text, mask, start).mean
    assert float((fitted - mean).abs().max()) < 0.3


def test_observation_dropout_hides_the_observation_in_training_only() -> None:
    torch.manual_seed(4)
    config = CONFIG.model_copy(update={"dropout": 0.0})  # only the observation is dropped
    prior = SkillPrior(VOCAB, config, SPEC, observation_dropout=0.9999)
    batch = step_batch()
    text, mask = batch["goal"], batch["goal_mask"]
    start = batch["observations"][:, 0]
    moved = (start + 1) % 3
    hidden = prior.train()(text, mask, start).mean, prior(text, mask, moved).mean
    assert torch.allclose(*hidden)
    seen = prior.eval()(text, mask, start).mean, prior(text, mask, moved).mean
    assert not torch.allclose(*seen)


def test_a_prior_that_reads_the_next_instruction_reads_each_with_the_one_after_it() -> None:
    from slhsp.models.prior import FOLLOWED_BY, prior_input, prior_inputs

    plan = ["go to the desk", "pick up the clock", "go to the lamp"]
    assert prior_inputs(plan, False) == plan
    assert prior_inputs(plan, True) == [
        f"go to the desk{FOLLOWED_BY}pick up the clock",
        f"pick up the clock{FOLLOWED_BY}go to the lamp",
        "go to the lamp",  # the last reads itself alone, as in training
    ]
    assert prior_input("go to the desk", None, True) == "go to the desk"
    assert prior_input("go to the desk", "pick up the clock", False) == "go to the desk"
