"""Replay the ALFRED expert in the symbolic simulator and measure how faithful it is.

The expert's low actions are mapped to the project's action ids and their object class
(``expert_actions``: for PutObject the receptacle's class), exactly what a model outputs, and
executed from the trial's initial state. A replay records which actions failed, whether the
goal holds at the end, and for each subgoal whether ALFRED's check of it
(:mod:`slhsp.envs.alfred.subgoals`), armed at its first action as subtask evaluation arms it,
held by its last; and whether the whole plan was completed in order as ALFRED's task tracks it
(``plan_completed``: one subgoal missed stops the index there).
``replay_split`` does this for a whole split and aggregates the rates.
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slhsp.envs.alfred.actions import ACTION_ID, execute
from slhsp.envs.alfred.batch import Skipped, map_trials, split_refs
from slhsp.envs.alfred.goals import goal_satisfied
from slhsp.envs.alfred.objects import CLASS_ID, object_class
from slhsp.envs.alfred.paths import resolve_root
from slhsp.envs.alfred.scene import Scene
from slhsp.envs.alfred.state import initial_state
from slhsp.envs.alfred.subgoals import SubgoalProgress
from slhsp.envs.alfred.trial import Trial


def expert_actions(trial: Trial) -> tuple[np.ndarray, np.ndarray]:
    """(action ids, object class ids or -1) of the trial's expert low actions."""
    actions = np.empty(len(trial.low_actions), dtype=np.int64)
    arguments = np.full(len(trial.low_actions), -1, dtype=np.int64)
    for t, action in enumerate(trial.low_actions):
        actions[t] = ACTION_ID[action.action]
        target = action.target_id
        if target is not None:
            arguments[t] = CLASS_ID[object_class(target)]
    return actions, arguments


@dataclass
class TrialReplay:
    """The outcome of replaying one trial's expert."""

    trial: str
    task_type: str
    floor_plan: str
    steps: int
    failed_steps: list[tuple[int, str, str]]  # (step, action, reason)
    goal: bool
    subgoals: list[tuple[str, bool]]  # (kind, check held after the subgoal's last action)
    plan_completed: bool = False  # every subgoal completed in order (ALFRED's index)
    instance_matches: int = 0
    instance_total: int = 0
    observations: np.ndarray | None = field(default=None, repr=False)

    @property
    def reason(self) -> str:
        """Why the replay failed ('' when it reached the goal)."""
        if self.goal:
            return ""
        if self.failed_steps:
            step, action, reason = self.failed_steps[0]
            return f"step {step} {action}: {reason}"
        missed = [kind for kind, ok in self.subgoals if not ok]
        return "goal not reached" + (
            f" (subgoal checks failed: {', '.join(missed)})" if missed else ""
        )


def replay_trial(scene: Scene, trial: Trial, record: bool = False) -> TrialReplay:
    """Replay the expert of ``trial`` in ``scene``; with ``record`` keep the observation
    before every action ([T, 32, 14] uint8, the episode's observations)."""
    from slhsp.envs.alfred.view import FEATURES

    assert trial.task_type is not None and trial.pddl is not None
    state = initial_state(scene, trial)
    actions, arguments = expert_actions(trial)
    spans = trial.subgoal_spans()
    starts = {first: j for j, (first, _) in enumerate(spans)}
    ends = {last: j for j, (_, last) in enumerate(spans)}
    observations = []
    failed: list[tuple[int, str, str]] = []
    subgoals: list[tuple[str, bool]] = []
    whole = SubgoalProgress(state, trial.subgoals)
    check: SubgoalProgress | None = None
    matches = total = 0
    for t, low in enumerate(trial.low_actions):
        if t in starts:
            check = SubgoalProgress(state, trial.subgoals, starts[t], starts[t])
        if record:
            observation = state.view().observation.copy()
            observation[0, FEATURES - 1] = state.last_failed
            observations.append(observation)
        target = low.target_id
        reason = execute(state, int(actions[t]), int(arguments[t]))
        state.last_failed = bool(reason)
        if reason:
            failed.append((t, low.action, reason))
        elif target is not None:
            total += 1
            matches += state.last_target == state.index_of.get(target, -2)
        whole.update(state, int(actions[t]))
        if check is not None:
            check.update(state, int(actions[t]))
        if t in ends and check is not None:
            subgoals.append((trial.subgoals[ends[t]].kind, check.done))
    return TrialReplay(
        trial=trial.ref.key,
        task_type=trial.task_type,
        floor_plan=trial.floor_plan,
        steps=len(trial.low_actions),
        failed_steps=failed,
        goal=goal_satisfied(state, trial.task_type, trial.pddl),
        subgoals=subgoals,
        plan_completed=whole.done,
        instance_matches=matches,
        instance_total=total,
        observations=np.stack(observations) if record else None,
    )


def _replay_job(scene: Scene, trial: Trial) -> TrialReplay:
    return replay_trial(scene, trial)


@dataclass
class ReplayReport:
    """Aggregate of a split's replays."""

    split: str
    replays: list[TrialReplay]
    skipped: list[Skipped]
    seconds: float
    workers: int

    def to_dict(self) -> dict[str, Any]:
        """The JSON summary printed by ``slhsp sim replay --json``."""
        replays = self.replays
        steps = sum(r.steps for r in replays)
        failed = sum(len(r.failed_steps) for r in replays)
        kinds: Counter[str] = Counter()
        passed: Counter[str] = Counter()
        by_type: Counter[str] = Counter()
        goals_by_type: Counter[str] = Counter()
        for replay in replays:
            by_type[replay.task_type] += 1
            goals_by_type[replay.task_type] += replay.goal
            for kind, ok in replay.subgoals:
                kinds[kind] += 1
                passed[kind] += ok
        trials = len(replays)
        return {
            "split": self.split,
            "trials": trials,
            "skipped": len(self.skipped),
            "steps": steps,
            "action_success": _rate(steps - failed, steps),
            "trials_without_failed_action": _rate(sum(not r.failed_steps for r in replays), trials),
            "goal_success": _rate(sum(r.goal for r in replays), trials),
            "goal_success_by_task_type": {
                t: _rate(goals_by_type[t], n) for t, n in sorted(by_type.items())
            },
            "subgoal_success": {k: _rate(passed[k], n) for k, n in sorted(kinds.items())},
            "subgoal_success_all": _rate(sum(passed.values()), sum(kinds.values())),
            "plan_completed": _rate(sum(r.plan_completed for r in replays), trials),
            "instance_agreement": _rate(
                sum(r.instance_matches for r in replays), sum(r.instance_total for r in replays)
            ),
            "seconds": round(self.seconds, 2),
            "steps_per_s": round(steps / self.seconds) if self.seconds > 0 else None,
            "workers": self.workers,
        }

    def failures(self) -> list[tuple[str, str]]:
        """(trial, reason) of every replay that missed the goal."""
        return [(r.trial, r.reason) for r in self.replays if not r.goal]


def _rate(numerator: int, denominator: int) -> float | None:
    return round(numerator / denominator, 5) if denominator else None


def replay_split(
    split: str,
    alfred_root: str | Path | None = None,
    *,
    workers: int = 1,
    limit: int | None = None,
    skip_bad: bool = False,
    progress: bool = True,
) -> ReplayReport:
    """Replay every trial of ``split`` (or the first ``limit``) and aggregate the outcome."""
    root = resolve_root(alfred_root)
    start = time.perf_counter()
    refs = split_refs(root, split, limit)
    replays, skipped = map_trials(
        root, refs, _replay_job, workers=workers, skip_bad=skip_bad, progress=progress,
        description=f"replay {split}",
    )  # fmt: skip
    replays.sort(key=lambda r: r.trial)
    return ReplayReport(split, replays, skipped, time.perf_counter() - start, workers)
