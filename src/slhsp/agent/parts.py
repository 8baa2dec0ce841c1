"""The parts a lockstep agent is composed of, each behind a small protocol.

- a :class:`Planner` writes instructions: the describer (SLHSP, seq2seq2seq, pseudo-label), or
  the goal itself as the one instruction (seq2seq); the plan oracle replaces its plans from
  outside (``LockstepAgent.set_plans``);
- a :class:`Controller` is the low-level policy: it is conditioned on a text (skill prior ->
  skill decoder; or an instruction-conditioned policy) and gives the logits of each step;
- a :class:`Terminator` gives the probability that the subtask just ended (the separator, or
  nothing); the agent's step limit (``agent.max_subtask_steps``) and an oracle check from
  outside (``end_subtask``) end subtasks too.

Navigators are not a part of the agent: they need the environment, so evaluation's
:class:`~slhsp.evaluation.supervision.Supervisor` runs them and forces their actions
(``act(..., forced_actions=...)``). Per-row state of a part is a :class:`Rows` that the agent
compacts when episodes finish.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Protocol

import numpy as np
import torch
from torch import Tensor

from slhsp.agent.policy import Predictions
from slhsp.data.episode import Episode
from slhsp.models.blocks import KVCache


@dataclass
class Rows:
    """A part's state with one row per running episode: its caches and tensors."""

    caches: list[KVCache] = field(default_factory=list)

    def select(self, index: Tensor) -> None:
        """Keep only the rows ``index`` (episodes that finished are dropped)."""
        for cache in self.caches:
            cache.select(index)
        for item in fields(self):
            value = getattr(self, item.name)
            if isinstance(value, Tensor):
                setattr(self, item.name, value.index_select(0, index))


@dataclass
class ControllerRows(Rows):
    """A low-level policy's rows: at least the previous action and argument of each."""

    previous_action: Tensor | None = None  # [R]
    previous_argument: Tensor | None = None  # [R]


@dataclass(frozen=True)
class PrefixBatch:
    """The expert prefixes of B episodes, padded (one masked step for an episode without one).

    ``texts[i][j]``: the instruction of prefix segment j of episode i (the prefix's own plan
    texts, then the instruction the episode follows).
    """

    observations: Tensor  # [B, T, ...]
    actions: Tensor  # [B, T]
    arguments: Tensor  # [B, T]
    valid: Tensor  # [B, T] bool
    positions: Tensor  # [B, T]
    segments: Tensor  # [B, T] segment index, -1 on padding
    lengths: list[int]
    texts: list[list[str]]

    @property
    def has(self) -> Tensor:
        """[B] bool: the episode has a prefix."""
        return torch.as_tensor(self.lengths, device=self.actions.device) > 0


class Planner(Protocol):
    """Writes each episode's instructions from its goal and the instructions so far."""

    stepwise: bool
    """True: a subtask end asks for the next instruction and outside plans may replace its own;
    False: the goal is the one instruction of the whole episode."""

    def plan_ahead(
        self, goals: Sequence[str], plans: Sequence[Sequence[str]]
    ) -> list[list[str | None]] | None:
        """Each episode's whole plan at the start (None: nothing written ahead)."""
        ...

    def next_instructions(
        self, goals: Sequence[str], plans: Sequence[Sequence[str]]
    ) -> list[str | None]:
        """The next instruction of each episode (None: the plan is over)."""
        ...


class Controller(Protocol):
    """The low-level policy: conditioned on a text, it scores each step's actions."""

    start_token: int
    stop_action: int | None
    """An action that ends the episode when the policy takes it (None: none does)."""

    def start(self, goals: Sequence[str]) -> ControllerRows:
        """Fresh rows for these episodes."""
        ...

    def feed(self, rows: ControllerRows, goals: Sequence[str], prefix: PrefixBatch) -> None:
        """Read the expert prefixes into the rows (caches), as in training."""
        ...

    def condition(self, rows: ControllerRows, which: Tensor, goals: list[str],
                  instructions: list[str]) -> None:  # fmt: skip
        """Condition rows ``which`` on their episodes' new instruction."""
        ...

    def step(
        self, rows: ControllerRows, observations: Tensor, positions: Tensor
    ) -> tuple[Tensor, Tensor | None]:
        """Action logits [R, 1, A] and argument logits [R, 1, G] (None: no arguments)."""
        ...

    def teacher_forced(self, episodes: Sequence[Episode], instructions: str) -> Predictions:
        """Greedy predictions at every step of expert episodes (offline ``v_exact``)."""
        ...


class Terminator(Protocol):
    """Says, after every action, how likely the current subtask has just ended."""

    def start(self, goals: Sequence[str]) -> Rows:
        """Fresh rows for these episodes."""
        ...

    def feed(self, rows: Rows, prefix: PrefixBatch) -> None:
        """Read the expert prefixes into the rows."""
        ...

    def end_probabilities(
        self, rows: Rows, observations: Tensor, actions: Tensor, arguments: Tensor,
        positions: Tensor,
    ) -> np.ndarray:  # fmt: skip
        """[R] probability that the action just taken ended the subtask."""
        ...


class NoTerminator:
    """A policy without a separator: its subtasks end only at the step limit or from outside."""

    def start(self, goals: Sequence[str]) -> Rows:
        """No state."""
        return Rows()

    def feed(self, rows: Rows, prefix: PrefixBatch) -> None:
        """Nothing to read."""

    def end_probabilities(
        self, rows: Rows, observations: Tensor, actions: Tensor, arguments: Tensor,
        positions: Tensor,
    ) -> np.ndarray:  # fmt: skip
        """Zero for every row."""
        return np.zeros(actions.shape[0], dtype=np.float32)
