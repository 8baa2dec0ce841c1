"""The skill VAE: segment-wise posterior, decoder reading its own segment's z, Eq. 5 loss."""

from __future__ import annotations

import pytest
import torch

from slhsp.envs.base import ActionSpace
from slhsp.models.observation import previous_actions
from slhsp.models.skills import SkillModel, action_nll, segment_positions
from tests.models.helpers import CONFIG, SPACE, SPEC, VOCAB, step_batch


def _model(**kwargs: object) -> SkillModel:
    torch.manual_seed(0)
    return SkillModel(SPEC, SPACE, VOCAB, CONFIG, **kwargs).eval()  # type: ignore[arg-type]


def _posterior(model: SkillModel, batch: dict[str, torch.Tensor]) -> torch.Tensor:
    return model.posterior(
        batch["observations"], batch["actions"], batch["arguments"], batch["segments"], 3,
        batch.get("goal"), batch.get("goal_mask"),
    ).mean  # fmt: skip


def test_segment_positions_restart_at_each_segment() -> None:
    segments = torch.tensor([[0, 0, 1, 1, 1, 2, -1]])
    assert segment_positions(segments).tolist() == [[0, 1, 0, 1, 2, 0, 0]]


def test_posterior_of_a_segment_depends_only_on_its_own_steps() -> None:
    model, batch = _model(), step_batch()
    base = _posterior(model, batch)
    changed = dict(batch, observations=batch["observations"].clone())
    changed["observations"][0, 2:5] = (changed["observations"][0, 2:5] + 1) % 3  # segment 1
    other = _posterior(model, changed)
    assert torch.allclose(base[0, 0], other[0, 0]) and torch.allclose(base[0, 2], other[0, 2])
    assert not torch.allclose(base[0, 1], other[0, 1])
    assert torch.allclose(base[1:], other[1:])


def test_encoder_reads_the_goal_only_when_asked() -> None:
    batch = step_batch()
    other_goal = dict(batch, goal=(batch["goal"] + 1) % VOCAB)
    plain, with_goal = _model(), _model(encoder_goal=True)
    assert torch.allclose(_posterior(plain, batch), _posterior(plain, other_goal))
    assert not torch.allclose(_posterior(with_goal, batch), _posterior(with_goal, other_goal))


def _decode(model: SkillModel, batch: dict[str, torch.Tensor], z: torch.Tensor) -> torch.Tensor:
    logits, _ = model.decode(
        batch["observations"], batch["actions"], batch["arguments"], batch["step_valid"], z,
        batch["segments"],
    )  # fmt: skip
    return logits


def test_each_step_reads_the_skill_of_its_own_segment_and_the_past_only() -> None:
    model, batch = _model(), step_batch()
    z = torch.randn(3, 3, CONFIG.z_dim)
    base = _decode(model, batch, z)
    new_z = z.clone()
    new_z[0, 2] += 1.0  # segment 2 of episode 0 covers steps 5-6
    changed = _decode(model, batch, new_z)
    assert torch.allclose(base[0, :5], changed[0, :5], atol=1e-6)
    assert not torch.allclose(base[0, 5:], changed[0, 5:])
    later = dict(batch, actions=batch["actions"].clone())
    later["actions"][0, 3] = (later["actions"][0, 3] + 1) % 4  # input of step 4 onwards
    moved = _decode(model, later, z)
    assert torch.allclose(base[0, :4], moved[0, :4], atol=1e-6)
    assert not torch.allclose(base[0, 4], moved[0, 4])


def test_cached_step_by_step_decoding_matches_teacher_forcing() -> None:
    model, batch = _model(), step_batch()
    z = torch.randn(3, 3, CONFIG.z_dim)
    full = _decode(model, batch, z)
    previous, previous_args = previous_actions(batch["actions"], batch["arguments"], 4)
    caches = model.decoder.new_caches()
    ones = torch.ones(3, 1, dtype=torch.bool)
    online = []
    for t in range(7):
        z_t = z[torch.arange(3), batch["segments"][:, t].clamp(min=0)][:, None]
        logits, _ = model.decode_extend(
            batch["observations"][:, t : t + 1], previous[:, t : t + 1],
            previous_args[:, t : t + 1], torch.full((3, 1), t), ones, z_t,
            torch.zeros(3, 1, dtype=torch.long), caches,
        )  # fmt: skip
        online.append(logits)
    valid = batch["step_valid"]
    assert torch.allclose(full[valid], torch.cat(online, 1)[valid], atol=1e-5)


def test_argument_loss_only_on_steps_that_take_an_argument() -> None:
    batch = step_batch()
    actions, args, valid = batch["actions"], batch["arguments"], batch["step_valid"]
    action_logits = torch.zeros(3, 7, 4)
    argument_logits = torch.zeros(3, 7, 2, requires_grad=True)
    total = action_nll(action_logits, argument_logits, actions, args, valid)
    takes = (args >= 0) & valid
    expected = (
        torch.log(torch.tensor(4.0)) * valid.sum() + torch.log(torch.tensor(2.0)) * takes.sum()
    )
    assert torch.allclose(total, expected)
    total.backward()
    assert argument_logits.grad is not None
    assert bool((argument_logits.grad[~takes] == 0).all())


def test_no_argument_head_without_arguments() -> None:
    model = SkillModel(SPEC, ActionSpace(("a", "b", "c", "d")), VOCAB, CONFIG)
    assert model.decoder.argument_head is None
    batch = step_batch()
    out = model.loss(dict(batch, arguments=torch.full_like(batch["arguments"], -1)), 0.01)
    assert torch.isfinite(out.total)


@pytest.mark.parametrize("estimator", ["analytic", "sample"])
def test_elbo_loss_counts_steps_and_weights_the_kl_by_beta(estimator: str) -> None:
    model, batch = _model().train(), step_batch()
    torch.manual_seed(3)
    zero_beta = model.loss(batch, 0.0, estimator)  # type: ignore[arg-type]
    torch.manual_seed(3)
    with_beta = model.loss(batch, 1.0, estimator)  # type: ignore[arg-type]
    kl = with_beta.metrics["kl_per_skill"][0]  # type: ignore[index]
    assert int(with_beta.count) == 15 and int(with_beta.metrics["kl_per_skill"][1]) == 6  # type: ignore[index]
    assert torch.allclose(with_beta.total - zero_beta.total, kl, atol=1e-4)
    with_beta.total.backward()
    assert model.encoder.head.linear.weight.grad is not None


def test_skill_dropout_hides_z_from_the_decoder_in_training_only() -> None:
    batch = step_batch()
    model = _model().train()
    model.zero_grad()
    model.loss(batch, 0.0, skill_dropout=1.0).total.backward()
    grads = [p.grad for p in model.encoder.parameters() if p.grad is not None]
    assert grads  # the encoder is still in the graph ...
    assert all(float(g.abs().sum()) == 0.0 for g in grads)  # ... but no z reached the decoder
    model.zero_grad()
    model.loss(batch, 0.0, skill_dropout=0.0).total.backward()
    assert float(model.encoder.head.linear.weight.grad.abs().sum()) > 0  # type: ignore[union-attr]
    model.eval()
    torch.manual_seed(5)
    kept = model.loss(batch, 0.0, skill_dropout=0.0).total
    torch.manual_seed(5)
    assert torch.equal(kept, model.loss(batch, 0.0, skill_dropout=1.0).total)
