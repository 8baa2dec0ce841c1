"""Perturbed arrivals: the expert knocked off its pose after each Go to, and the way back."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from slhsp.envs.alfred.actions import ACTIONS
from slhsp.envs.alfred.episodes import PERTURBED, build_episodes
from slhsp.envs.alfred.paths import TrialRef
from slhsp.envs.alfred.perturb import perturb_trial
from slhsp.envs.alfred.scene import SceneLibrary
from slhsp.envs.alfred.state import initial_state
from tests.envs.alfred.conftest import TOY_TASK, TOY_TRIAL

NAVIGATION = {"MoveAhead", "RotateLeft", "RotateRight", "LookUp", "LookDown"}


def test_each_interaction_after_a_go_to_starts_from_the_way_back(
    toy_library: SceneLibrary,
) -> None:
    trial = toy_library.trial(TrialRef("train", TOY_TASK, TOY_TRIAL))
    scene = toy_library.scene(trial.floor_plan)
    result = perturb_trial(scene, trial, max_actions=2)
    assert result.failure == ""
    assert len(result.observations) == len(result.actions) == len(result.subgoals)
    expert = [(low.action, low.subgoal) for low in trial.low_actions]
    ours = [(ACTIONS[a], j) for a, j in zip(result.actions, result.subgoals, strict=True)]
    manipulations = [step for step in ours if step[0] not in NAVIGATION]
    assert manipulations == [step for step in expert if step[0] not in NAVIGATION]
    added = 0
    for j, subgoal in enumerate(trial.subgoals):
        theirs = [a for a, k in expert if k == j]
        mine = [a for a, k in ours if k == j]
        if j and trial.subgoals[j - 1].kind == "GotoLocation" and subgoal.kind != "GotoLocation":
            way_back = mine[: len(mine) - len(theirs)]
            assert mine[len(way_back) :] == theirs  # then the expert's own steps
            # undoing a MoveAhead takes 5 (there is no step back): 2 knocks, at most 10
            assert set(way_back) <= NAVIGATION and len(way_back) <= 10
            added += len(way_back)
        else:
            assert mine == theirs  # Go tos and the rest: the expert's steps
    assert added > 0 and len(ours) == len(expert) + added
    again = perturb_trial(scene, trial, max_actions=2)
    assert again.actions == result.actions  # seeded by the trial's id
    # the observation before the first step is the start's
    start = initial_state(scene, trial).view().observation
    assert np.array_equal(result.observations[0][1:], start[1:])


def test_max_actions_is_checked(toy_library: SceneLibrary) -> None:
    trial = toy_library.trial(TrialRef("train", TOY_TASK, TOY_TRIAL))
    with pytest.raises(ValueError, match="at least 1"):
        perturb_trial(toy_library.scene(trial.floor_plan), trial, max_actions=0)


def test_perturbed_episodes_name_their_expert_and_keep_instructions(toy_root: Path) -> None:
    expert = build_episodes("train", toy_root, progress=False).episodes
    perturbed = build_episodes("train", toy_root, progress=False, renavigation="perturbed").episodes
    assert len(perturbed) == len(expert)
    for ours, theirs in zip(perturbed, expert, strict=True):
        assert ours.trajectory_id == theirs.trajectory_id + PERTURBED
        assert ours.info["source_trajectory"] == theirs.trajectory_id
        assert [s.instruction for s in ours.subtasks] == [s.instruction for s in theirs.subtasks]
        assert len(ours) > len(theirs)
    with pytest.raises(ValueError, match="choose from scene, perturbed"):
        build_episodes("train", toy_root, progress=False, renavigation="sideways")


@pytest.mark.usefixtures("alfred_root")
def test_real_valid_unseen_trials_perturb(alfred_root: Path) -> None:
    report = build_episodes(
        "valid_unseen", alfred_root, limit=60, progress=False, renavigation="perturbed"
    )
    summary = report.summary()
    assert summary.get("renavigation_failed", 0) <= 0.02 * summary["trials"]  # 6 of 6,574 train
    assert all(e.info["replay_goal"] for e in report.episodes)
