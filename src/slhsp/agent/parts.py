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

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from typing import Protocol

import numpy as np
import torch
from torch import Tensor

from slhsp.agent.policy import AgentState, Predictions, Prefix
from slhsp.config import AgentConfig
from slhsp.data.episode import NO_ARGUMENT, Episode
from slhsp.envs.base import ObservationSpec
from slhsp.envs.grounding import Grounding, ObservationReader
from slhsp.envs.spec import SeenArguments
from slhsp.models.blocks import KVCache
from slhsp.training.examples import StepsExample, collate_steps, segment_ids
from slhsp.training.run import RunModels, environment_spec, seen_arguments_reader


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
    observation_reader: ObservationReader | None
    """A grounded planner's reader of observations (None: the planner reads none; the lockstep
    agent then keeps no grounding)."""
    grounded: bool
    """It reads each episode's :class:`~slhsp.envs.grounding.Grounding` (closed loop)."""

    def plan_ahead(
        self, goals: Sequence[str], plans: Sequence[Sequence[str]]
    ) -> list[list[str | None]] | None:
        """Each episode's whole plan at the start (None: nothing written ahead)."""
        ...

    def next_instructions(
        self,
        goals: Sequence[str],
        plans: Sequence[Sequence[str]],
        groundings: Sequence[Grounding] | None = None,
    ) -> list[str | None]:
        """The next instruction of each episode (None: the plan is over); a grounded planner
        reads ``groundings``."""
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
                  instructions: list[str], observations: Tensor) -> None:  # fmt: skip
        """Condition rows ``which`` on their episodes' new instruction, given the observation
        [len(which), *obs] at which the instruction starts."""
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


def prefix_batch(
    prefixes: Sequence[Prefix | None],
    instructions: Sequence[str] | None,
    shape: Sequence[int],
    device: torch.device,
) -> PrefixBatch:
    """The expert prefixes of a batch of episodes, padded, with each segment's text."""
    blank = StepsExample(np.zeros((1, *shape)), np.zeros(1, np.int64), np.full(1, NO_ARGUMENT))
    examples, segments, texts, lengths = [], [], [], []
    for i, prefix in enumerate(prefixes):
        if prefix is None or len(prefix) == 0:  # one padded step, hidden by the mask
            examples.append(blank)
            segments.append(torch.zeros(1, dtype=torch.long))
            texts.append([""])
            lengths.append(0)
            continue
        ends = prefix.segment_ends
        current = (instructions[i] if instructions is not None else None) or ""
        known = prefix.instructions
        examples.append(StepsExample(prefix.observations, prefix.actions, prefix.arguments))
        segments.append(torch.from_numpy(segment_ids(ends, len(prefix))))
        texts.append([known[j] if j < len(known) else current for j in range(len(ends))])
        lengths.append(len(prefix))
    batch = {k: v.to(device) for k, v in collate_steps(examples).items()}
    has = torch.as_tensor(lengths, device=device) > 0
    valid = batch["step_valid"] & has[:, None]
    segs = torch.nn.utils.rnn.pad_sequence(segments, batch_first=True, padding_value=-1)
    actions = batch["actions"]
    return PrefixBatch(
        observations=batch["observations"],
        actions=actions,
        arguments=batch["arguments"],
        valid=valid,
        positions=torch.arange(actions.shape[1], device=device).expand_as(actions),
        segments=torch.where(valid, segs.to(device), -1),
        lengths=lengths,
        texts=texts,
    )


def best_allowed(scores: Tensor, masks: Sequence[Tensor]) -> Tensor:
    """The best of each row's scores [R, K] among the entries every mask (bool [R, K]) allows,
    the masks narrowing in turn; a mask that would leave a row nothing is not applied to it."""
    allowed = torch.ones_like(scores, dtype=torch.bool)
    for mask in masks:
        narrowed = allowed & mask
        allowed = torch.where(narrowed.any(-1, keepdim=True), narrowed, allowed)
    return scores.masked_fill(~allowed, float("-inf")).argmax(-1)


@dataclass(frozen=True)
class ArgumentRules:
    """What the object class of an interaction may be: one the observation shows (``seen``,
    ``agent.arguments_in_view``), of those one its action applies to (``affordances``
    [actions, classes], ``agent.arguments_afford``), and of those one its instruction names
    (``named``, ``agent.arguments_named``); None: no such restriction."""

    seen: SeenArguments | None = None
    affordances: Tensor | None = None
    named: Callable[[str], Sequence[int]] | None = None

    def greedy(
        self,
        scores: Tensor,
        observations: Tensor,
        actions: Tensor,
        texts: Sequence[str | None] = (),
    ) -> Tensor:
        """The best class of each row's argument logits [R, O] for its action [R],
        observation [R, *obs] and instruction (``texts``), among the allowed ones (a
        restriction that would leave no class is not applied)."""
        masks = [] if self.seen is None else [self.seen(observations)]
        if self.affordances is not None:
            masks.append(self.affordances.to(actions.device)[actions])
        if self.named is not None and texts:
            masks.append(self._named(texts, scores))
        return best_allowed(scores, masks)

    def _named(self, texts: Sequence[str | None], scores: Tensor) -> Tensor:
        """bool [R, O]: the classes each row's instruction names (every class where none)."""
        assert self.named is not None
        mask = torch.zeros_like(scores, dtype=torch.bool)
        for row, text in enumerate(texts):
            ids = list(self.named(text)) if text else []
            if ids:
                mask[row, ids] = True
            else:
                mask[row] = True
        return mask


def argument_rules(models: RunModels, config: AgentConfig, steps: bool = True) -> ArgumentRules:
    """The restrictions ``config`` asks for, as the run's environment reads them; without
    ``steps`` (a flat policy, whose one instruction is the goal) no ``agent.arguments_named``:
    a goal names the task's objects, not every container or appliance its steps act on."""
    env = models.config.data.env
    seen = seen_arguments_reader(env, models.spaces.observation)
    spec = environment_spec(env)
    table = None if spec is None or not config.arguments_afford else spec.affordances
    named = None if spec is None or not (config.arguments_named and steps) else spec.named_arguments
    return ArgumentRules(
        seen if config.arguments_in_view else None,
        None if table is None else torch.from_numpy(table),
        named,
    )


@dataclass(frozen=True)
class ActionRule:
    """``agent.feasible_moves``: an action the observation shows cannot succeed
    (``possible`` [R, *obs] -> bool [R, actions]) is not chosen; None: any action."""

    possible: Callable[[Tensor], Tensor] | None = None

    def greedy(self, scores: Tensor, observations: Tensor) -> Tensor:
        """The best action of each row's logits [R, A] for its observation [R, *obs], among the
        possible ones (where the rule would leave none, among all)."""
        masks = [] if self.possible is None else [self.possible(observations).to(scores.device)]
        return best_allowed(scores, masks)


def action_rule(models: RunModels, config: AgentConfig) -> ActionRule:
    """The rule ``agent.feasible_moves`` asks for, as the run's environment reads it."""
    spec = environment_spec(models.config.data.env)
    possible = spec.possible_actions if spec is not None and config.feasible_moves else None
    return ActionRule(possible)


InReach = Callable[[np.ndarray, str, str], bool | None]
"""``(observation, instruction, next instruction)`` -> whether a Go to has arrived where the next
step can act, None where it cannot tell (:attr:`slhsp.envs.spec.EnvSpec.shows_in_reach`)."""


@dataclass(frozen=True)
class ArrivalRule:
    """``agent.arrival``: a Go to the policy walks ends once the rule reads that what the next
    instruction acts on is in reach (when ``ends``); with ``only``, the separator does not end
    one the rule can read (it walks until then, or to ``agent.max_subtask_steps``).
    ``agent.replan_unreached``: after a Go to that ended with it out of reach, and no closed
    container in reach that may hold it (``hides``), up to ``replaces`` other places are tried
    in a row."""

    reads: InReach
    only: bool = False
    ends: bool = True
    replaces: int = 0
    hides: Callable[[np.ndarray], bool] | None = None

    def readings(
        self,
        state: AgentState,
        observations: Sequence[np.ndarray | None] | np.ndarray,
        forced_actions: Sequence[int] | None = None,
    ) -> dict[int, bool]:
        """Whether each running episode that walks a Go to the rule can read (no forced action
        now, no instruction pending) has arrived."""
        found: dict[int, bool] = {}
        for i in state.running:
            seen = observations[i]
            if state.needs_instruction[i] or seen is None:
                continue
            if forced_actions is not None and forced_actions[i] >= 0:
                continue
            text, after = state.instructions[i] or "", state.following(i) or ""
            arrived = self.reads(np.asarray(seen), text, after)
            if arrived is not None:
                found[i] = arrived
        return found


def arrival_rule(models: RunModels, config: AgentConfig) -> ArrivalRule | None:
    """The rule ``agent.arrival`` and ``agent.replan_unreached`` ask for, as the run's
    environment reads it (None: the separator alone and no replanning, or nothing to read)."""
    spec = environment_spec(models.config.data.env)
    ends = config.arrival != "separator"
    if not (ends or config.replan_unreached) or spec is None or spec.shows_in_reach is None:
        return None
    return ArrivalRule(
        spec.shows_in_reach,
        config.arrival == "in_reach_only",
        ends,
        config.replan_unreached,
        spec.hides_in_reach,
    )


def observation_tensor(
    observations: Sequence[np.ndarray | None] | np.ndarray,
    rows: Sequence[int],
    spec: ObservationSpec,
    device: torch.device,
) -> Tensor:
    """The observations of ``rows`` stacked as the networks read them ([R, ...])."""
    stacked = np.stack([np.asarray(observations[i]) for i in rows])
    if spec.kind == "categorical":
        return torch.as_tensor(stacked.astype(np.int64, copy=False), device=device)
    return torch.as_tensor(stacked, dtype=torch.float32, device=device)


def with_forced(
    chosen: Tensor,
    chosen_args: Tensor,
    rows: Sequence[int],
    forced_actions: Sequence[int] | None,
    forced_arguments: Sequence[int] | None,
) -> tuple[Tensor, Tensor, np.ndarray]:
    """The chosen actions with the forced ones (``>= 0``) in their place, and which were."""
    forced = np.zeros(len(rows), dtype=bool)
    if forced_actions is None:
        return chosen, chosen_args, forced
    device = chosen.device
    wanted = np.asarray(forced_actions, dtype=np.int64)[list(rows)]
    forced = wanted >= 0
    given = np.full(len(rows), NO_ARGUMENT, dtype=np.int64)
    if forced_arguments is not None:
        given = np.asarray(forced_arguments, dtype=np.int64)[list(rows)]
    use = torch.as_tensor(forced, device=device)
    chosen = torch.where(use, torch.as_tensor(wanted, device=device), chosen)
    chosen_args = torch.where(use, torch.as_tensor(given, device=device), chosen_args)
    return chosen, chosen_args, forced
