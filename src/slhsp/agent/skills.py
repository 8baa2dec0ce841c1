"""SLHSP's low level as the agent's controller: skill prior p(z | g) -> skill decoder.

Each instruction becomes a skill z (the prior's mean, or a sample with
``agent.sample_skill``); the decoder acts greedily from z and the whole history, keeping the
keys and values of past steps (``models/blocks.KVCache``), so one step costs one query per
episode. An expert prefix is decoded with the skill encoder's posterior mean of each of its
segments, as in training.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch import Tensor

from slhsp.agent.parts import ControllerRows, PrefixBatch
from slhsp.agent.policy import Predictions
from slhsp.agent.texts import TextIds
from slhsp.data.episode import NO_ARGUMENT, Episode
from slhsp.models.observation import previous_actions
from slhsp.models.prior import prior_input
from slhsp.training.run import RunModels


@dataclass
class SkillRows(ControllerRows):
    """The decoder's caches, the previous action and the skill z of each running episode."""

    z: Tensor | None = None  # [R, Z]


class SkillController:
    """Skill prior + skill decoder of a trained SLHSP run."""

    stop_action = None

    def __init__(
        self, models: RunModels, texts: TextIds, sample_skill: bool, generator: torch.Generator
    ) -> None:
        assert models.skills is not None and models.prior is not None
        self.models = models
        self.skills = models.skills
        self.prior = models.prior
        self.texts = texts
        self.sample_skill = sample_skill
        self.generator = generator
        self.start_token = self.skills.actions.start
        # p(z | g_j, g_j+1): the agent hands ``condition`` the instruction planned after each
        self.reads_following = self.prior.reads_following

    def start(self, goals: Sequence[str]) -> SkillRows:
        """Fresh decoder caches, z = 0 and the start token."""
        count, device = len(goals), self.texts.device
        return SkillRows(
            caches=self.skills.decoder.new_caches(),
            previous_action=torch.full((count,), self.start_token, device=device),
            previous_argument=torch.full((count,), NO_ARGUMENT, device=device),
            z=torch.zeros(count, self.models.config.model.z_dim, device=device),
        )

    def feed(self, rows: ControllerRows, goals: Sequence[str], prefix: PrefixBatch) -> None:
        """Decode the prefixes into the caches, each segment with its posterior mean."""
        skills = self.skills
        segs = prefix.segments
        use_goal = skills.encoder.use_goal
        goal_ids, goal_mask = self.texts.batch(goals) if use_goal else (None, None)
        posterior = skills.posterior(
            prefix.observations, prefix.actions, prefix.arguments, segs, int(segs.max()) + 1,
            goal_ids, goal_mask,
        )  # fmt: skip
        previous, previous_args = previous_actions(
            prefix.actions, prefix.arguments, skills.actions.start
        )
        skills.decode_extend(
            prefix.observations, previous, previous_args, prefix.positions, prefix.valid,
            posterior.mean, segs, rows.caches,
        )  # fmt: skip

    def condition(
        self,
        rows: ControllerRows,
        which: Tensor,
        goals: list[str],
        instructions: list[str],
        observations: Tensor,
        following: Sequence[str | None] | None = None,
    ) -> None:
        """z of each new instruction: the prior's mean, or a sample from it (p(z | g), or
        p(z | g, o_m) at the observation where the instruction starts; with ``following``, the
        instructions planned after them, p(z | g_j, g_j+1))."""
        assert isinstance(rows, SkillRows) and rows.z is not None
        start = observations if self.prior.reads_observation else None
        if following is not None:
            reads = self.prior.reads_following
            pairs = zip(instructions, following, strict=True)
            instructions = [prior_input(g, after, reads) for g, after in pairs]
        prior = self.prior(*self.texts.batch(instructions), start)
        if self.sample_skill:
            noise = torch.randn(prior.mean.shape, generator=self.generator, device=which.device)
            z = prior.mean + prior.stddev * noise
        else:
            z = prior.mean
        rows.z[which] = z

    def step(
        self, rows: ControllerRows, observations: Tensor, positions: Tensor
    ) -> tuple[Tensor, Tensor | None]:
        """The decoder's logits of one step of every running episode."""
        assert isinstance(rows, SkillRows) and rows.z is not None
        assert rows.previous_action is not None and rows.previous_argument is not None
        ones = torch.ones(positions.shape[0], 1, dtype=torch.bool, device=positions.device)
        return self.skills.decode_extend(
            observations, rows.previous_action[:, None], rows.previous_argument[:, None],
            positions, ones, rows.z[:, None], torch.zeros_like(positions), rows.caches,
        )  # fmt: skip

    def teacher_forced(
        self, episodes: Sequence[Episode], instructions: str, batch_size: int = 32
    ) -> Predictions:
        """Greedy predictions under teacher forcing (:func:`~slhsp.agent.teacher_forcing.
        slhsp_teacher_forced`)."""
        from slhsp.agent.teacher_forcing import slhsp_teacher_forced

        return slhsp_teacher_forced(
            self.models, episodes, instructions, batch_size, self.texts.device
        )
