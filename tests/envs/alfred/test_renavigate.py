"""Renavigated demonstrations: the expert's manipulations from the ``scene`` navigator's poses."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from slhsp.envs.alfred.actions import ACTIONS
from slhsp.envs.alfred.episodes import RENAVIGATED, build_episodes
from slhsp.envs.alfred.paths import TrialRef
from slhsp.envs.alfred.renavigate import renavigate_trial
from slhsp.envs.alfred.scene import SceneLibrary
from tests.envs.alfred.conftest import TOY_TASK, TOY_TRIAL

NAVIGATION = {"MoveAhead", "RotateLeft", "RotateRight", "LookUp", "LookDown"}


def test_toy_trial_keeps_the_manipulations_and_reaches_the_goal(toy_library: SceneLibrary) -> None:
    ref = TrialRef("train", TOY_TASK, TOY_TRIAL)
    trial = toy_library.trial(ref)
    result = renavigate_trial(toy_library.scene(trial.floor_plan), trial)
    assert result.failure == ""
    assert len(result.observations) == len(result.actions) == len(result.subgoals)
    expert = [
        (low.action, low.subgoal) for low in trial.low_actions if low.action not in NAVIGATION
    ]
    ours = [
        (ACTIONS[a], j) for a, j in zip(result.actions, result.subgoals, strict=True)
        if ACTIONS[a] not in NAVIGATION
    ]  # fmt: skip
    assert ours == expert  # every manipulation, in order, in its own subgoal
    for j, subgoal in enumerate(trial.subgoals):  # Go tos hold navigation only
        steps = [ACTIONS[a] for a, k in zip(result.actions, result.subgoals, strict=True) if k == j]
        assert not steps or (subgoal.kind == "GotoLocation") == (set(steps) <= NAVIGATION)


def test_renavigated_episodes_name_their_expert_and_keep_instructions(
    toy_root: Path, toy_library: SceneLibrary
) -> None:
    expert = build_episodes("train", toy_root, progress=False).episodes
    renavigated = build_episodes("train", toy_root, progress=False, renavigation="scene").episodes
    assert len(renavigated) == len(expert)
    for ours, theirs in zip(renavigated, expert, strict=True):
        assert ours.trajectory_id == theirs.trajectory_id + RENAVIGATED
        assert ours.info["source_trajectory"] == theirs.trajectory_id
        assert ours.goal == theirs.goal and ours.info["expert_steps"] == len(theirs)
        assert ours.observations.shape[1:] == theirs.observations.shape[1:]
    first, expert_first = renavigated[0], expert[0]
    kept = [(s.kind, s.instruction) for s in first.subtasks]
    assert kept == [(s.kind, s.instruction) for s in expert_first.subtasks if s.end >= s.start]
    # a subtask's steps are the expert's manipulation, or the navigator's path to it
    for subtask in first.subtasks:
        names = {ACTIONS[a] for a in first.actions[subtask.start : subtask.end + 1]}
        assert (names <= NAVIGATION) == (subtask.kind == "GotoLocation")


def test_an_unreachable_target_is_reported_not_kept(toy_library: SceneLibrary) -> None:
    from dataclasses import replace

    trial = toy_library.trial(TrialRef("train", TOY_TASK, TOY_TRIAL))
    # the Pickup after the first Go to names an object the scene does not have
    lows = [
        replace(low, object_id="Apple|9.00|9.00|9.00") if low.action == "PickupObject" else low
        for low in trial.low_actions
    ]
    result = renavigate_trial(
        toy_library.scene(trial.floor_plan), replace(trial, low_actions=tuple(lows))
    )
    assert result.failure.startswith("subgoal 0 (GotoLocation)")


@pytest.mark.usefixtures("alfred_root")
def test_most_real_valid_unseen_trials_renavigate(alfred_root: Path) -> None:
    report = build_episodes(
        "valid_unseen", alfred_root, limit=60, progress=False, renavigation="scene"
    )
    summary = report.summary()
    kept = summary["trials"] - summary.get("renavigation_failed", 0)
    assert kept >= 0.9 * summary["trials"]  # 96.5 % of the whole split
    steps = {e.trajectory_id: (len(e), e.info["expert_steps"]) for e in report.episodes}
    ours, theirs = np.sum(list(steps.values()), axis=0)
    assert ours < theirs  # the navigator's shortest paths
