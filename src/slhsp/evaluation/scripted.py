"""Scripted policies that bound any learned one: the expert replayed, random actions, and none.

Both satisfy the Policy contract (``slhsp.agent.policy``), so they run through exactly the code that
evaluates SLHSP and the baselines. They check an environment and the evaluation itself: the
expert must reach every goal and subtask and match every action (100 %), random actions must
score low.

- :class:`ExpertPolicy` knows the expert episodes. It identifies each started episode by its
  episode id when the caller gives them (evaluation does), else by its goal (and the expert
  prefix, in low-level mode) narrowed by the observations it is shown; it takes the expert's
  next action, plans the expert's plan texts and ends at the end of the expert's trajectory (or
  subtask, in low-level mode).
- :class:`RandomPolicy` takes uniformly random actions (and object classes for interactions)
  from one generator per episode, seeded by its seed, the goal and the prefix length (so an
  episode acts the same in any batch and any process), and ends after ``max_steps`` steps
  (``max_subtask_steps`` in low-level mode).
- :class:`NoPolicy` has no low level at all: it follows the plan it is given (the plan oracle)
  and every action must come from an oracle or a navigator; a step nobody forces ends the
  episode (``no_oracle_action``). With the manipulation oracle and a navigator it measures the
  ceiling that the scaffolding leaves to the learned parts (``slhsp sim ceiling``).
"""

from __future__ import annotations

import zlib
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from slhsp.agent.policy import (
    END_OF_PLAN,
    MAX_SUBTASK_STEPS,
    STOPPED,
    SUBTASK_DONE,
    AgentState,
    Prefix,
)
from slhsp.data.episode import NO_ARGUMENT, Episode
from slhsp.envs.base import ActionSpace


@dataclass
class ScriptedState(AgentState):
    """An ``AgentState`` with what a scripted policy tracks per episode."""

    candidates: list[list[Episode]] = field(default_factory=list)
    positions: list[int] = field(default_factory=list)  # next expert step
    last_steps: list[int] = field(default_factory=list)  # last step to take
    rngs: list[np.random.Generator] = field(default_factory=list)


def _new_state(
    goals: Sequence[str],
    instructions: Sequence[str] | None,
    prefixes: Sequence[Prefix | None] | None,
) -> tuple[ScriptedState, list[Prefix | None]]:
    """A fresh state of ``len(goals)`` episodes, and the prefixes as a list (None for none)."""
    count = len(goals)
    prefixes = list(prefixes) if prefixes is not None else [None] * count
    state = ScriptedState.fresh(goals, instructions, prefixes)
    assert isinstance(state, ScriptedState)
    state.steps[:] = [len(p) if p is not None else 0 for p in prefixes]
    return state, prefixes


class _Scripted:
    """Control calls shared by the scripted policies."""

    space: ActionSpace

    def stop(self, state: AgentState, episodes: Sequence[int], reason: str = STOPPED) -> None:
        """Mark episodes as finished by the caller."""
        for i in episodes:
            if not state.done[i]:
                state.done[i], state.reasons[i] = True, reason

    def end_subtask(self, state: AgentState, episodes: Sequence[int]) -> None:
        """End the current subtask (low-level mode: the episode)."""
        for i in episodes:
            if state.done[i]:
                continue
            state.subtask_ended[i] = True
            state.note_subtask_end(i, SUBTASK_DONE)
            if state.low_level:
                state.done[i], state.reasons[i] = True, SUBTASK_DONE
            else:
                self._next_subtask(state, i)

    def force_instruction(self, state: AgentState, episode: int, text: str) -> None:
        """Follow ``text`` from the next step (recorded in the plan)."""
        state.plans[episode].append(text)
        state.instructions[episode] = text
        state.subtask_steps[episode] = 0

    def plan(self, state: AgentState) -> list[str | None]:
        """The current instruction of every episode."""
        return list(state.instructions)

    def _next_subtask(self, state: AgentState, i: int) -> None:
        state.subtask_steps[i] = 0

    def act(
        self,
        state: ScriptedState,
        observations: Sequence[np.ndarray | None] | np.ndarray,
        forced_actions: Sequence[int] | None = None,
        forced_arguments: Sequence[int] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The next action of every running episode: the forced one, else the script's."""
        count = len(state.goals)
        actions = np.full(count, -1, dtype=np.int64)
        arguments = np.full(count, NO_ARGUMENT, dtype=np.int64)
        state.subtask_ended[:] = False
        for i in state.running:
            state.steps[i] += 1
            state.subtask_steps[i] += 1
            if forced_actions is not None and forced_actions[i] >= 0:
                actions[i] = forced_actions[i]
                if forced_arguments is not None:
                    arguments[i] = forced_arguments[i]
                continue
            actions[i], arguments[i] = self._choose(state, i, np.asarray(observations[i]))
        return actions, arguments

    def _choose(self, state: ScriptedState, i: int, observation: np.ndarray) -> tuple[int, int]:
        raise NotImplementedError


class ExpertPolicy(_Scripted):
    """Replays the expert episodes it was given (see the module docstring)."""

    def __init__(self, episodes: Sequence[Episode], space: ActionSpace) -> None:
        self.space = space
        self.by_goal: dict[str, list[Episode]] = defaultdict(list)
        self.by_id: dict[str, Episode] = {}
        for episode in episodes:
            self.by_goal[episode.goal].append(episode)
            self.by_id[episode.episode_id] = episode

    def start(
        self,
        goals: Sequence[str],
        instructions: Sequence[str] | None = None,
        prefixes: Sequence[Prefix | None] | None = None,
        episode_ids: Sequence[str] | None = None,
    ) -> ScriptedState:
        """Begin one episode per goal (low-level mode: one expert subtask after its prefix)."""
        state, prefix_list = _new_state(goals, instructions, prefixes)
        ids: Sequence[str | None] = episode_ids if episode_ids is not None else [None] * len(goals)
        for goal, prefix, episode_id in zip(goals, prefix_list, ids, strict=True):
            if episode_id is not None and episode_id in self.by_id:
                known = [self.by_id[episode_id]]
            else:
                known = self.by_goal.get(goal, [])
            if not known:
                raise ValueError(f"ExpertPolicy: no expert episode has the goal {goal!r}")
            start = len(prefix) if prefix is not None else 0
            if prefix is not None and start:
                known = [
                    e
                    for e in known
                    if len(e) > start and np.array_equal(e.actions[:start], prefix.actions)
                ] or known
            state.candidates.append(known)
            state.positions.append(start)
            last = len(known[0]) - 1
            if instructions is not None:
                last = next((s.end for s in known[0].subtasks if s.end >= start), last)
            state.last_steps.append(last)
        if instructions is None:
            for i in range(len(goals)):
                self._set_instruction(state, i)
        return state

    def _choose(self, state: ScriptedState, i: int, observation: np.ndarray) -> tuple[int, int]:
        """The expert's next action; the episode (or subtask) ends after the expert's last."""
        t = state.positions[i]
        longer = [e for e in state.candidates[i] if len(e) > t] or state.candidates[i]
        seen = [e for e in longer if np.array_equal(e.observations[t], observation)]
        state.candidates[i] = seen or longer
        expert = state.candidates[i][0]
        if not state.low_level:
            state.last_steps[i] = len(expert) - 1
        state.positions[i] = t + 1
        if t + 1 > state.last_steps[i]:
            state.done[i] = True
            state.reasons[i] = SUBTASK_DONE if state.low_level else END_OF_PLAN
        elif not state.low_level:
            self._set_instruction(state, i)
        return int(expert.actions[t]), int(expert.action_args[t])

    def teacher_forced(
        self, episodes: Sequence[Episode], instructions: str = "plan"
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """The expert's own actions and arguments (whatever conditions them)."""
        del instructions
        return [(e.actions.copy(), e.action_args.copy()) for e in episodes]

    def _next_subtask(self, state: AgentState, i: int) -> None:
        assert isinstance(state, ScriptedState)
        state.subtask_steps[i] = 0
        expert = state.candidates[i][0]
        t = state.positions[i]
        current = next((s for s in expert.subtasks if s.start <= t <= s.end), None)
        state.positions[i] = current.end + 1 if current is not None else len(expert)
        if state.positions[i] > state.last_steps[i]:
            state.done[i], state.reasons[i] = True, END_OF_PLAN
            return
        self._set_instruction(state, i)

    def _set_instruction(self, state: ScriptedState, i: int) -> None:
        """The plan text of the expert subtask at the episode's next step."""
        expert = state.candidates[i][0]
        t = state.positions[i]
        count = sum(1 for s in expert.subtasks if s.start <= t)
        while len(state.plans[i]) < count:
            text = expert.subtasks[len(state.plans[i])].plan_text or ""
            state.plans[i].append(text)
            state.instructions[i] = text
            state.subtask_steps[i] = 0


class RandomPolicy(_Scripted):
    """Uniformly random actions (see the module docstring)."""

    def __init__(
        self, space: ActionSpace, seed: int = 0, max_steps: int = 100, max_subtask_steps: int = 30
    ) -> None:
        self.space = space
        self.seed = seed
        self.max_steps = max_steps
        self.max_subtask_steps = max_subtask_steps

    def start(
        self,
        goals: Sequence[str],
        instructions: Sequence[str] | None = None,
        prefixes: Sequence[Prefix | None] | None = None,
        episode_ids: Sequence[str] | None = None,
    ) -> ScriptedState:
        """Begin one episode per goal."""
        del episode_ids
        state, prefix_list = _new_state(goals, instructions, prefixes)
        state.rngs = [
            np.random.default_rng([self.seed, _crc(goal), len(prefix) if prefix else 0])
            for goal, prefix in zip(goals, prefix_list, strict=True)
        ]
        return state

    def _choose(self, state: ScriptedState, i: int, observation: np.ndarray) -> tuple[int, int]:
        """A random action (and object class for an interaction); the end after the limit."""
        rng = state.rngs[i]
        action, argument = int(rng.integers(self.space.num_actions)), NO_ARGUMENT
        if self.space.needs_argument(action) and self.space.num_arguments:
            argument = int(rng.integers(self.space.num_arguments))
        limit = self.max_subtask_steps if state.low_level else self.max_steps
        taken = state.subtask_steps[i] if state.low_level else state.steps[i]
        if taken >= limit:
            state.done[i] = True
            state.reasons[i] = MAX_SUBTASK_STEPS if state.low_level else END_OF_PLAN
        return action, argument

    def teacher_forced(
        self, episodes: Sequence[Episode], instructions: str = "plan"
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Random predictions at every step (seeded by the episode id)."""
        del instructions
        out = []
        for episode in episodes:
            rng = np.random.default_rng([self.seed, _crc(episode.episode_id)])
            actions = rng.integers(self.space.num_actions, size=len(episode))
            arguments = np.full(len(episode), NO_ARGUMENT, dtype=np.int64)
            if self.space.num_arguments:
                takes = np.isin(actions, sorted(self.space.interactions))
                arguments[takes] = rng.integers(self.space.num_arguments, size=int(takes.sum()))
            out.append((actions.astype(np.int64), arguments))
        return out


class NoPolicy(_Scripted):
    """No low-level policy: it follows the plan it is given, and acts only when forced."""

    def __init__(self, space: ActionSpace) -> None:
        self.space = space

    def start(
        self,
        goals: Sequence[str],
        instructions: Sequence[str] | None = None,
        prefixes: Sequence[Prefix | None] | None = None,
        episode_ids: Sequence[str] | None = None,
    ) -> ScriptedState:
        """Begin one episode per goal; its plan comes from ``set_plans``."""
        del episode_ids
        state, _ = _new_state(goals, instructions, prefixes)
        state.planned = [[] for _ in goals]
        return state

    def set_plans(self, state: AgentState, plans: Sequence[Sequence[str]]) -> None:
        """The plan of each episode (the plan oracle)."""
        state.planned = [list(plan) for plan in plans]
        for i in range(len(plans)):
            self._next_instruction(state, i)

    def _next_subtask(self, state: AgentState, i: int) -> None:
        self._next_instruction(state, i)

    def _next_instruction(self, state: AgentState, i: int) -> None:
        planned = state.planned[i]
        if len(state.plans[i]) >= len(planned):
            state.done[i], state.reasons[i] = True, END_OF_PLAN
            return
        text = planned[len(state.plans[i])] or ""
        state.plans[i].append(text)
        state.instructions[i] = text
        state.subtask_steps[i] = 0

    def _choose(self, state: ScriptedState, i: int, observation: np.ndarray) -> tuple[int, int]:
        """Nobody forced this step: the episode ends without acting."""
        state.done[i], state.reasons[i] = True, NO_ORACLE_ACTION
        return -1, NO_ARGUMENT

    def teacher_forced(
        self, episodes: Sequence[Episode], instructions: str = "plan"
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """No predictions: every step is -1."""
        del instructions
        return [
            (np.full(len(e), -1, dtype=np.int64), np.full(len(e), NO_ARGUMENT)) for e in episodes
        ]


NO_ORACLE_ACTION = "no_oracle_action"
"""NoPolicy's end reason when a step had no forced action."""


def _crc(text: str) -> int:
    return zlib.crc32(text.encode("utf-8"))
