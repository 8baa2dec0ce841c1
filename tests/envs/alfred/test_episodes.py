"""Episodes: one per annotation, shared observations, subtasks, alignment of high_descs."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from slhsp.data.store import load_episodes, save_episodes
from slhsp.envs.alfred.episodes import align_subtasks, build_episodes
from slhsp.envs.alfred.objects import CLASS_ID
from slhsp.envs.alfred.scene import SceneLibrary
from slhsp.envs.alfred.trial import Annotation
from tests.envs.alfred.conftest import TOY_TASK, TOY_TRIAL


def test_one_episode_per_annotation(toy_root: Path, tmp_path: Path) -> None:
    report = build_episodes("train", toy_root, progress=False)
    first, second = report.episodes
    assert first.episode_id == f"train/{TOY_TASK}/{TOY_TRIAL}/0"
    assert first.trajectory_id == second.trajectory_id == f"train/{TOY_TASK}/{TOY_TRIAL}"
    assert first.observations is second.observations and first.observations.shape == (13, 32, 14)
    assert first.goal == "Heat an apple and put it on the counter."
    assert first.actions.tolist()[:3] == [0, 5, 2]  # MoveAhead, PickupObject, RotateRight
    assert first.action_args[1] == CLASS_ID["Apple"] and first.action_args[0] == -1
    assert first.action_args[4] == CLASS_ID["Microwave"]  # PutObject names the receptacle
    kinds = [s.kind for s in first.subtasks]
    assert kinds == ["GotoLocation", "PickupObject", "GotoLocation", "HeatObject",
                     "GotoLocation", "PutObject"]  # fmt: skip
    assert first.subtasks[0].template == "Go to the counter"
    assert first.subtasks[2].template == "Go to the microwave"
    assert first.subtasks[1].template is None and first.is_annotated
    # the second annotation has one description too few: kept, but without instructions
    assert second.is_segmented and not second.is_annotated
    assert report.alignment == {"exact": 1, "merged": 0, "unaligned": 1}
    info = first.info
    for key in ("split", "task", "trial", "annotation", "task_type", "floor_plan"):
        assert key in info
    assert info["replay_goal"] is True and info["replay_failures"] == 0
    path = save_episodes(tmp_path / "toy.npz", report.episodes)
    loaded = load_episodes(path)
    assert [e.episode_id for e in loaded] == [e.episode_id for e in report.episodes]
    assert np.array_equal(loaded[1].observations, first.observations)


def test_two_slice_subgoals_merge_when_described_as_one(toy_library: SceneLibrary) -> None:
    from dataclasses import replace

    from slhsp.envs.alfred.paths import TrialRef

    trial = toy_library.trial(TrialRef("train", TOY_TASK, TOY_TRIAL))
    sub = list(trial.subgoals)
    sub[4] = replace(sub[5], index=4, kind="SliceObject", args=("apple",))
    sub[5] = replace(sub[5], kind="SliceObject", args=("apple",))
    trial = replace(trial, subgoals=tuple(sub))
    descs = tuple(f"step {i}" for i in range(5))
    subtasks, status = align_subtasks(trial, Annotation("goal", descs))
    assert status == "merged" and len(subtasks) == 5
    assert subtasks[-1].kind == "SliceObject" and subtasks[-1].instruction == "step 4"
    assert subtasks[-1].start == trial.subgoal_spans()[4][0]
