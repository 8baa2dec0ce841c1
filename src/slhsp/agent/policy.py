"""The contract every trained method's agent satisfies, and the state it steps episodes with.

SLHSP's agent, the baselines' and the scripted ones all step many episodes in lockstep through
the same calls, so evaluation, experiments and the demo treat them alike:

- ``start(goals, instructions=None, prefixes=None, episode_ids=None) -> AgentState``: begin B
  episodes; with ``instructions`` only the low-level policy runs (subtask evaluation), with
  ``prefixes`` the expert steps before the agent takes over are fed first;
- ``act(state, observations, forced_actions=None, forced_arguments=None)``: actions [B] and
  object arguments [B] (action -1 for episodes that are done);
- ``stop(state, episodes)``, ``end_subtask(state, episodes)``,
  ``force_instruction(state, episode, text)``: control from outside (environment limits, a
  navigator taking over a subtask);
- ``teacher_forced(episodes, instructions)``: the action and argument predicted at every step
  of expert episodes given the expert history (offline v_exact), each ground-truth subtask
  conditioned on its plan text, its human instruction, or the describer's prediction.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from slhsp.data.episode import Episode
from slhsp.data.matching import Predictions
from slhsp.envs.base import ActionSpace
from slhsp.envs.grounding import GroundingMemory

RUNNING = ""
END_OF_PLAN = "end_of_plan"
MAX_SUBTASKS = "max_subtasks"
SUBTASK_DONE = "subtask_done"
MAX_SUBTASK_STEPS = "max_subtask_steps"
IN_REACH = "in_reach"  # agent.arrival: a Go to ended where the next step can act
STOPPED = "stopped"
STOP_ACTION = "stop_action"

TeacherForced = Callable[[Sequence[Episode], str], Predictions]
"""``(episodes, instructions) -> predictions``: a policy's teacher-forced predictor."""


@dataclass(frozen=True)
class Prefix:
    """Expert steps taken before the agent takes over (subtask evaluation).

    ``ends`` are the inclusive last steps of the subtasks inside the prefix (the whole prefix
    is one segment when empty); a skill decoder reads each with the skill encoder's posterior
    mean as its z, as in training. ``instructions`` are those subtasks' plan texts: the
    planner's context in the full agent.
    """

    observations: np.ndarray
    actions: np.ndarray
    arguments: np.ndarray
    ends: tuple[int, ...] = ()
    instructions: tuple[str, ...] = ()

    @classmethod
    def of_episode(cls, episode: Episode, until_step: int) -> Prefix:
        """The first ``until_step`` steps of an expert episode, with its subtasks before that."""
        done = [s for s in episode.subtasks if s.end < until_step]
        ends = tuple(s.end for s in done)
        if until_step and (not ends or ends[-1] != until_step - 1):
            ends = (*ends, until_step - 1)
        return cls(
            episode.observations[:until_step],
            episode.actions[:until_step],
            episode.action_args[:until_step],
            ends,
            tuple(s.plan_text or "" for s in done),
        )

    def __len__(self) -> int:
        return int(self.actions.shape[0])

    @property
    def segment_ends(self) -> tuple[int, ...]:
        """The inclusive subtask ends, the whole prefix as one segment when none are given."""
        return self.ends or (len(self) - 1,)


@dataclass
class AgentState:
    """Where each of B lockstep episodes stands (index i = the i-th goal given to ``start``)."""

    goals: list[str]
    low_level: bool
    done: np.ndarray  # [B] bool
    reasons: list[str]  # why each episode ended ("" while running)
    instructions: list[str | None]  # current instruction
    plans: list[list[str]]  # instructions so far (prefix ones included), current last
    steps: np.ndarray  # [B] steps in the history (prefix included)
    subtask_steps: np.ndarray  # [B] steps taken under the current instruction
    end_probability: np.ndarray  # [B] end-of-subtask probability after the last action
    subtask_ended: np.ndarray  # [B] bool: the last action ended a subtask
    subtask_causes: list[str] = field(default_factory=list)
    """Why the policy last ended each episode's subtask (``subtask_done`` for the terminator or
    the caller, ``max_subtask_steps``); read and cleared by the evaluation's records."""
    # ---- the lockstep agent's bookkeeping: one row per running episode ----
    rows: list[int] = field(default_factory=list)
    needs_instruction: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    # a new instruction is given to the controller at the next step, with its observation
    unconditioned: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    # a grounded planner's memory of each episode (None: the planner reads no grounding)
    grounding: list[GroundingMemory] | None = None
    planned: list[list[str | None]] = field(default_factory=list)
    latest: Any = None  # the observations last read (``observe``), for rules read at planning
    # agent.replan_unreached: per episode, the Go tos that ended out of reach in this place
    unreached: list[list[str]] = field(default_factory=list)
    controller: Any = None  # the low-level policy's per-row state
    terminator: Any = None  # the subtask terminator's per-row state

    @property
    def running(self) -> list[int]:
        """Indices of the episodes still running."""
        return [i for i in range(len(self.goals)) if not self.done[i]]

    def finish(self, i: int, reason: str) -> None:
        """End episode i for ``reason``."""
        self.done[i] = True
        self.reasons[i] = reason
        self.needs_instruction[i] = False

    def begin(self, i: int, text: str) -> None:
        """Start ``text`` as episode i's next instruction (a new subtask, no step taken yet)."""
        self.plans[i].append(text)
        self.instructions[i] = text
        self.needs_instruction[i] = False
        self.subtask_steps[i] = 0

    def following(self, i: int) -> str | None:
        """The instruction planned after episode i's current one (None: none planned yet)."""
        ahead = self.planned[i] if i < len(self.planned) else []
        done = self.plans[i]
        if len(ahead) > len(done) and ahead[: len(done)] == done:
            return ahead[len(done)]
        return None

    def note_subtask_end(self, i: int, cause: str) -> None:
        """Record why episode i's current subtask ended."""
        if len(self.subtask_causes) < len(self.goals):
            self.subtask_causes.extend([""] * (len(self.goals) - len(self.subtask_causes)))
        self.subtask_causes[i] = cause

    @classmethod
    def fresh(
        cls,
        goals: Sequence[str],
        instructions: Sequence[str] | None = None,
        prefixes: Sequence[Prefix | None] | None = None,
        **extra: Any,
    ) -> AgentState:
        """A state of ``len(goals)`` new episodes (``instructions``: low-level mode, each
        episode following its text; ``prefixes``: their instructions open each plan)."""
        count = len(goals)
        for name, given in (("instructions", instructions), ("prefixes", prefixes)):
            if given is not None and len(given) != count:
                raise ValueError(f"{len(given)} {name} for {count} goals")
        prefix_list = list(prefixes) if prefixes is not None else [None] * count
        state = cls(
            goals=list(goals),
            low_level=instructions is not None,
            done=np.zeros(count, dtype=bool),
            reasons=[RUNNING] * count,
            instructions=[None] * count,
            plans=[list(p.instructions) if p is not None else [] for p in prefix_list],
            steps=np.zeros(count, dtype=np.int64),
            subtask_steps=np.zeros(count, dtype=np.int64),
            end_probability=np.zeros(count, dtype=np.float32),
            subtask_ended=np.zeros(count, dtype=bool),
            rows=list(range(count)),
            needs_instruction=np.ones(count, dtype=bool),
            unconditioned=np.zeros(count, dtype=bool),
            unreached=[[] for _ in range(count)],
            **extra,
        )
        if instructions is not None:
            for i, text in enumerate(instructions):
                state.plans[i].append(text)
                state.instructions[i] = text
            state.needs_instruction[:] = False
        return state


@runtime_checkable
class Policy(Protocol):
    """A batched agent: the calls evaluation makes of every method."""

    space: ActionSpace

    def start(
        self,
        goals: Sequence[str],
        instructions: Sequence[str] | None = None,
        prefixes: Sequence[Prefix | None] | None = None,
        episode_ids: Sequence[str] | None = None,
    ) -> AgentState:
        """Begin one episode per goal (low-level mode when instructions are given)."""
        ...

    def act(
        self,
        state: AgentState,
        observations: Sequence[np.ndarray | None] | np.ndarray,
        forced_actions: Sequence[int] | None = None,
        forced_arguments: Sequence[int] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Actions and arguments for the current observations of every episode."""
        ...

    def stop(self, state: AgentState, episodes: Sequence[int], reason: str = ...) -> None:
        """Mark episodes as finished by the caller."""
        ...

    def end_subtask(self, state: AgentState, episodes: Sequence[int]) -> None:
        """End the current subtask of these episodes."""
        ...

    def force_instruction(self, state: AgentState, episode: int, text: str) -> None:
        """Make an episode follow ``text`` from its next step."""
        ...

    def teacher_forced(
        self, episodes: Sequence[Episode], instructions: str = "plan"
    ) -> Predictions:
        """Predicted (actions [T], arguments [T]) per episode under teacher forcing.

        ``instructions``: "plan" (``Subtask.plan_text``), "human" or "describer".
        """
        ...
