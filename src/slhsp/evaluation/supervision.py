"""Who executes each instruction of an online episode, and the record of how it went.

A :class:`Supervisor` sits between the lockstep loop (:mod:`slhsp.evaluation.online`) and the
policy. Before every step it lets the policy plan, notices each new instruction, and decides
who executes it:

- the **navigator** (``navigate=True``, "+nav"): a navigation instruction ("Go to the X") is
  executed by the environment's rule-based navigator (``env.navigate(text, following)``, with
  the next planned instruction when the policy has planned it); the subtask ends when the path
  is used up (``navigator_arrived``). When the navigator has no path the policy executes it,
  and the record says why (``navigator_refused``: ``absent``, nothing the instruction names is
  in the scene; ``unreachable``, no pose reaches it). A refused Go to can be rewritten by the
  policy's describer (``agent.replan_absent``, record end ``replanned``); with
  ``agent.replan_steps`` so can a step that acts on an object the scene lacks, before the Go
  to that leads to it (the Go to's ``next_refused``) or in its place.
- the **expert** (``oracles.manipulation``): a non-navigation instruction is executed by the
  expert's own actions of the expert plan's next non-navigation subtask (``expert_done`` at
  their end). That subtask is the first not yet completed by ALFRED's subgoal index, and never
  one the oracle already replayed.
- else the **policy** (its decoder), which ends the subtask itself (``separator``, or
  ``max_subtask_steps``); with ``oracles.boundaries`` the separator is off and the subtask ends
  when the expert subtask that was current at its start has been completed by the checks
  (``check_met``), or at the step limit.

The oracles follow the *pose-free* subgoal index (``env.subgoals_completed(pose_free=True)``:
a GotoLocation also counts once the subgoal after it is completed), so that they work after a
navigator that goes to its own pose (``scene``), where ALFRED's index stays at the Go to.

``oracles.plan`` gives the policy the ground-truth plan texts instead of its describer.

Each instruction gets an :class:`InstructionRecord`: its text, who executed it, its steps (and
how many were forced) with each action's name (and object class; ``!`` marks a failed one), why
it ended, and the expert plan's subgoal index before and after it.
An episode's verdict says which failure it was: ``success``, ``subtask_failed`` (the first
instruction after which the subgoal index had not moved; its kind is the subgoal it was
waiting for), or ``plan_ended`` (every instruction moved the index, but the plan ended
before the goal was met). Its ``failed_subgoal_pose_free`` is the first subgoal other than a
GotoLocation that the pose-free index never passed: the interaction that failed, even where
ALFRED's index stopped at a Go to the navigator ended elsewhere.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from slhsp.data.episode import NO_ARGUMENT, Episode
from slhsp.envs.base import Environment

ORACLES = ("plan", "boundaries", "manipulation")
"""The parts of the agent an oracle can stand in for (``--oracle``)."""
POLICY, NAVIGATOR, EXPERT = "policy", "navigator", "expert"
"""Who executed an instruction."""
SEPARATOR, STEP_LIMIT = "separator", "max_subtask_steps"
ARRIVED, EXPERT_DONE, CHECK_MET = "navigator_arrived", "expert_done", "check_met"
REPLANNED = "replanned"
"""The end of a step the navigator refused, which the describer replaced
(``agent.replan_absent``, ``agent.replan_steps``)."""
ABSENT = "absent"
"""The navigator's refusal when nothing the instruction names is in the scene."""
MAX_REPLANS = 3
"""Instructions written in place of refused ones in a row, at most."""
EPISODE_END = "episode:"
"""Prefix of an instruction's end when the episode ended during it (``episode:max_steps``)."""
SUCCESS, SUBTASK_FAILED, PLAN_ENDED = "success", "subtask_failed", "plan_ended"
PLAN_ENDS = ("policy:end_of_plan", "policy:max_subtasks")
MAX_ROUNDS = 1000
"""Bound on plan / end-subtask rounds in one step (zero-length paths end at once)."""
_POLICY_ENDS = {"subtask_done": SEPARATOR, "max_subtask_steps": STEP_LIMIT, "in_reach": "in_reach"}


@dataclass(frozen=True)
class Oracles:
    """Which parts of the agent are replaced by ground truth (see the module docstring)."""

    plan: bool = False
    boundaries: bool = False
    manipulation: bool = False

    @classmethod
    def parse(cls, names: Sequence[str]) -> Oracles:
        """From names such as ``["plan", "boundaries"]`` (ValueError on an unknown one)."""
        unknown = sorted(set(names) - set(ORACLES))
        if unknown:
            raise ValueError(f"unknown oracle {unknown[0]!r}; oracles: {', '.join(ORACLES)}")
        return cls(**{name: name in names for name in ORACLES})

    @property
    def names(self) -> tuple[str, ...]:
        """The oracles in use, in ``ORACLES`` order."""
        return tuple(name for name in ORACLES if getattr(self, name))

    @property
    def label(self) -> str:
        """``plan+boundaries``, or ``none``."""
        return "+".join(self.names) or "none"


@dataclass
class InstructionRecord:
    """How one instruction of an episode was executed."""

    text: str
    executor: str = POLICY
    steps: int = 0
    forced_steps: int = 0
    end: str = ""
    subgoals_before: int | None = None
    subgoals_after: int | None = None
    pose_free_after: int | None = None  # the pose-free index after it
    failed_actions: int = 0  # actions under it that failed (the environment's count)
    navigator_refused: str = ""  # +nav: why the navigator gave no path (absent, unreachable)
    next_refused: list[str] = field(default_factory=list)  # +nav: planned next steps replaced
    # agent.replan_unreached: the Go tos before it that ended out of reach in its place
    after_unreached: int = 0
    actions: list[str] = field(default_factory=list)  # "Name" or "Name(Class)", "!" if failed

    @property
    def progressed(self) -> bool | None:
        """Whether the expert plan's subgoal index moved during it (None: not tracked)."""
        if self.subgoals_before is None or self.subgoals_after is None:
            return None
        return self.subgoals_after > self.subgoals_before


@dataclass(frozen=True)
class Verdict:
    """Which failure an episode was, for the report."""

    kind: str  # success, subtask_failed, plan_ended (or goal_not_met when untracked)
    failed_subgoal: str = ""  # the expert subgoal kind the failed instruction waited for
    failed_instruction: int = -1  # its position in the episode's instructions
    failed_subgoal_pose_free: str = ""  # the first non-Go to subgoal the pose-free index missed


@dataclass
class _Track:
    """The supervisor's bookkeeping of one episode."""

    seen: int  # instructions in the plan when last looked at
    records: list[InstructionRecord] = field(default_factory=list)
    queue: deque[tuple[int, int]] | None = None  # forced actions of the current instruction
    cause: str = ""  # why the supervisor ended the current subtask
    boundary: int | None = None  # subgoal count that ends the current instruction (oracle)
    replayed: int = 0  # the manipulation oracle's next expert subtask
    closed: bool = False
    failures: int = 0  # the environment's failed actions when the current instruction began
    refused: list[str] = field(default_factory=list)  # Go tos replaced in this place, in order


class Supervisor:
    """The executors and records of one lockstep batch (see the module docstring)."""

    def __init__(
        self,
        policy: Any,
        state: Any,
        envs: Sequence[Environment],
        episodes: Sequence[Episode],
        navigate: bool = False,
        oracles: Oracles | None = None,
    ) -> None:
        self.policy, self.state = policy, state
        self.envs, self.episodes = list(envs), list(episodes)
        self.navigate = navigate
        self.oracles = oracles or Oracles()
        self.tracks = [
            _Track(seen=len(plan) - (text is not None))
            for plan, text in zip(state.plans, state.instructions, strict=True)
        ]
        if not state.low_level and getattr(policy, "plan", None) is None:
            raise TypeError(
                f"evaluation needs {type(policy).__name__}.plan(state) to know each episode's "
                "instruction before it acts"
            )
        if self.oracles.names and state.low_level:
            raise ValueError("oracles stand in for parts of the full agent: whole tasks only")
        if self.oracles.plan:
            set_plans = getattr(policy, "set_plans", None)
            if set_plans is None:
                raise ValueError(f"{type(policy).__name__} plans nothing: no plan oracle for it")
            set_plans(state, [[s.plan_text or "" for s in e.subtasks] for e in episodes])
        self._threshold: float | None = None
        if self.oracles.boundaries:
            if not hasattr(policy, "threshold"):
                raise ValueError(f"{type(policy).__name__} has no separator to replace")
            self._threshold = policy.threshold
            policy.threshold = float("inf")  # the separator never ends a subtask (until close)
        if self.oracles.names and any(env.subgoals_completed() is None for env in self.envs):
            raise ValueError("oracles need an environment that tracks the expert's subgoals")

    # ---- before each step ----------------------------------------------------------------------

    def forced(self) -> tuple[np.ndarray, np.ndarray]:
        """Plan, start the new instructions' executors, end used-up ones; forced actions and
        arguments [B] of the next step (-1: the policy decides)."""
        state, count = self.state, len(self.tracks)
        for _ in range(MAX_ROUNDS):
            if not state.low_level:
                self.policy.plan(state)
            for i in state.running:
                self._sync(i)
            finished = [i for i in state.running if self.tracks[i].queue == deque()]
            if not finished:
                break
            for i in finished:
                track = self.tracks[i]
                track.cause = ARRIVED if track.records[-1].executor == NAVIGATOR else EXPERT_DONE
                track.queue = None
            self.policy.end_subtask(state, finished)
        actions = np.full(count, -1, dtype=np.int64)
        arguments = np.full(count, NO_ARGUMENT, dtype=np.int64)
        for i in state.running:
            queue = self.tracks[i].queue
            if queue:
                actions[i], arguments[i] = queue.popleft()
        return actions, arguments

    def acted(self, actions: np.ndarray, forced: np.ndarray, arguments: np.ndarray) -> None:
        """Count and name the step each acting episode takes under its current instruction (the
        one ``forced`` saw: an instruction a policy sets while acting starts at the next step)."""
        for i in np.flatnonzero(actions >= 0):
            track = self.tracks[i]
            if track.records:
                record = track.records[-1]
                record.steps += 1
                record.forced_steps += int(forced[i] >= 0)
                space = self.envs[i].action_space
                record.actions.append(space.step_name(int(actions[i]), int(arguments[i])))

    def failed(self, i: int) -> None:
        """Mark episode ``i``'s last step as one that failed."""
        records = self.tracks[i].records
        if records and records[-1].actions:
            records[-1].actions[-1] += "!"

    def stepped(self) -> None:
        """After the environments stepped: end the subtasks whose oracle boundary was met."""
        ended = []
        for i in self.state.running:
            track = self.tracks[i]
            if track.boundary is not None and track.queue is None:
                done = self.envs[i].subgoals_completed(pose_free=True)
                if done is not None and done >= track.boundary:
                    track.cause, track.boundary = CHECK_MET, None
                    ended.append(i)
        if ended:
            self.policy.end_subtask(self.state, ended)

    # ---- at the end ------------------------------------------------------------------------

    def close(self) -> None:
        """Give the policy back its separator threshold (after the boundaries oracle)."""
        if self._threshold is not None:
            self.policy.threshold, self._threshold = self._threshold, None

    def records(self, i: int, end: str) -> tuple[InstructionRecord, ...]:
        """Episode ``i``'s instruction records, the open one closed with the episode's end."""
        track = self.tracks[i]
        if track.records and not track.closed:
            self._close(i, self._end_cause(i) or EPISODE_END + end)
            track.closed = True
        return tuple(track.records)

    def verdict(self, i: int, success: bool, end: str) -> Verdict:
        """Which failure episode ``i`` was (call after ``records``)."""
        if success:
            return Verdict(SUCCESS)
        env, records = self.envs[i], self.tracks[i].records
        completed = env.subgoals_completed()
        if completed is None:
            return Verdict("goal_not_met")
        missed = _first_interaction(env, env.subgoals_completed(pose_free=True))
        for k, record in enumerate(records):
            if record.progressed is False:
                assert record.subgoals_before is not None
                return Verdict(SUBTASK_FAILED, env.subgoal_kind(record.subgoals_before), k, missed)
        if end in PLAN_ENDS:
            return Verdict(PLAN_ENDED, env.subgoal_kind(completed), failed_subgoal_pose_free=missed)
        return Verdict(SUBTASK_FAILED, env.subgoal_kind(completed), len(records) - 1, missed)

    # ---- internals -------------------------------------------------------------------------

    def _sync(self, i: int) -> None:
        """Notice a new (or replaced) current instruction of episode i and start it."""
        state, track = self.state, self.tracks[i]
        plan = state.plans[i]
        text = state.instructions[i]
        if text is None:
            return
        replaced = (
            len(plan) == track.seen
            and track.records
            and track.records[-1].steps == 0
            and track.records[-1].text != text
        )
        if len(plan) == track.seen and not replaced:
            return
        if replaced:
            track.records.pop()  # never acted on: replaced by force_instruction
        elif track.records:
            self._close(i, self._end_cause(i) or POLICY)
        track.seen = len(plan)
        track.cause, track.queue, track.boundary = "", None, None
        self._start(i, text)

    def _close(self, i: int, end: str) -> None:
        env, track = self.envs[i], self.tracks[i]
        record = track.records[-1]
        record.end = end
        record.subgoals_after = env.subgoals_completed()
        record.pose_free_after = env.subgoals_completed(pose_free=True)
        record.failed_actions = env.failures - track.failures

    def _end_cause(self, i: int) -> str:
        """Why the current instruction ended: the supervisor's reason, else the policy's (read
        once: the policy's note is cleared either way)."""
        causes = getattr(self.state, "subtask_causes", None)
        cause = causes[i] if causes else ""
        if causes:
            causes[i] = ""
        return self.tracks[i].cause or _POLICY_ENDS.get(cause, cause)

    def _start(self, i: int, text: str, replanned: bool = False) -> None:
        """Open instruction ``text``'s record and give it its executor."""
        env, episode, track = self.envs[i], self.episodes[i], self.tracks[i]
        if not replanned:
            track.refused = []
        record = InstructionRecord(text, subgoals_before=env.subgoals_completed())
        unreached = getattr(self.state, "unreached", None)
        record.after_unreached = len(unreached[i]) if unreached else 0
        track.records.append(record)
        track.closed, track.failures = False, env.failures
        navigation = env.is_navigation(text)
        if self.navigate:
            if navigation:
                record.next_refused = _replanned_ahead(self.policy, self.state, env, i)
            path = env.navigate(text, _following(self.state, i))  # None: not a navigation one
            if path is not None:
                record.executor, track.queue = NAVIGATOR, deque(path)
                return
            if navigation:
                record.navigator_refused = env.navigation_refusal(text)
                if record.navigator_refused == ABSENT and self._replanned(i, text):
                    return
            elif env.lacks(text) and self._replanned(i, text, interaction=True):
                record.navigator_refused = ABSENT
                return
        if not navigation and self.oracles.manipulation:
            steps = self._expert_steps(i, env, episode)
            if steps is not None:
                record.executor, track.queue = EXPERT, deque(steps)
                return
        if self.oracles.boundaries:
            current = _current_subtask(env, episode)
            if current is not None:
                spans = env.subtask_subgoals(episode)
                assert spans is not None
                track.boundary = spans[current][1] + 1

    def _replanned(self, i: int, text: str, interaction: bool = False) -> bool:
        """Whether the policy wrote another instruction in place of the refused ``text`` (a Go
        to, ``agent.replan_absent``; an ``interaction``, ``agent.replan_steps``); its record
        ends ``replanned`` and the new one starts."""
        track = self.tracks[i]
        replan = getattr(self.policy, "replan", None)
        if replan is None or len(track.refused) >= MAX_REPLANS:
            return False
        track.refused.append(text)
        new = replan(self.state, i, text, tried=tuple(track.refused), interaction=interaction)
        if new is None:
            return False
        self._close(i, REPLANNED)
        self._start(i, new, replanned=True)
        return True

    def _expert_steps(
        self, i: int, env: Environment, episode: Episode
    ) -> list[tuple[int, int]] | None:
        """The expert's actions of the next non-navigation subtask to replay (None: none)."""
        track = self.tracks[i]
        current = _current_subtask(env, episode)
        j = max(track.replayed, current if current is not None else len(episode.subtasks))
        subtasks = episode.subtasks
        while j < len(subtasks) and env.is_navigation(subtasks[j].plan_text or ""):
            j += 1
        if j >= len(subtasks):
            return None
        track.replayed = j + 1
        subtask = subtasks[j]
        return [
            (int(episode.actions[t]), int(episode.action_args[t]))
            for t in range(subtask.start, subtask.end + 1)
        ]


def _following(state: Any, i: int) -> str | None:
    """The instruction the policy has planned after episode i's current one, if it has."""
    following = getattr(state, "following", None)
    return following(i) if following is not None else None


def _replanned_ahead(policy: Any, state: Any, env: Environment, i: int) -> list[str]:
    """Before a Go to of episode i: the planned steps after it that the policy rewrote because
    they act on an object the scene lacks (``agent.replan_steps``), in order; the last one
    written stays planned."""
    replan = getattr(policy, "replan", None)
    refused: list[str] = []
    following = _following(state, i)
    while (
        replan is not None
        and following is not None
        and len(refused) < MAX_REPLANS
        and not env.is_navigation(following)
        and env.lacks(following)
    ):
        refused.append(following)
        following = replan(state, i, following, tried=tuple(refused), ahead=True)
    return refused if following is not None else refused[:-1]


def _first_interaction(env: Environment, completed: int | None) -> str:
    """The kind of the first subgoal from index ``completed`` on that is no GotoLocation
    (the last one's kind when only Go tos are left; "" past the end)."""
    if completed is None:
        return ""
    k = completed
    while env.subgoal_kind(k) == "GotoLocation" and env.subgoal_kind(k + 1):
        k += 1
    return env.subgoal_kind(k)


def _current_subtask(env: Environment, episode: Episode) -> int | None:
    """The first subtask of ``episode`` whose subgoals are not all completed by the pose-free
    index (None: all are)."""
    completed = env.subgoals_completed(pose_free=True)
    spans = env.subtask_subgoals(episode)
    if completed is None or spans is None:
        return None
    return next((j for j, (_, last) in enumerate(spans) if last >= completed), None)


def record_rows(records: Sequence[InstructionRecord]) -> list[dict[str, Any]]:
    """The records as plain dictionaries (for JSON lines)."""
    return [asdict(record) for record in records]
