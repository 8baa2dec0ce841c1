"""Reading traj_data.json: the stripped files, the full release's extra fields, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from slhsp.envs.alfred.paths import AlfredDataError, list_trials, resolve_root
from slhsp.envs.alfred.trial import TrialError, read_trial
from tests.envs.alfred.conftest import APPLE, MICROWAVE, toy_trial_json


def write(tmp_path: Path, content: object) -> Path:
    path = tmp_path / "task-1" / "trial_x" / "traj_data.json"
    path.parent.mkdir(parents=True)
    path.write_text(content if isinstance(content, str) else json.dumps(content))
    return path


def test_reads_the_toy_trial(tmp_path: Path) -> None:
    trial = read_trial(write(tmp_path, toy_trial_json()))
    assert trial.has_plan and trial.floor_plan == "FloorPlan999"
    assert [s.kind for s in trial.subgoals] == [
        "GotoLocation", "PickupObject", "GotoLocation", "HeatObject", "GotoLocation", "PutObject"
    ]  # fmt: skip
    heat = trial.subgoals[3]
    assert (heat.target, heat.target_id, heat.receptacle) == ("Apple", APPLE, "Microwave")
    assert trial.subgoals[1].source == ("CounterTop", (0.0, 0.9, 1.0))
    assert trial.subgoal_spans()[3] == (3, 10)
    assert trial.low_actions[4].target_id == MICROWAVE


def test_accepts_full_release_fields(tmp_path: Path) -> None:
    raw = toy_trial_json()
    raw["images"] = [{"high_idx": 0, "image_name": "000000000.jpg", "low_idx": 0}]
    raw["plan"]["low_actions"][1]["discrete_action"]["args"] = {
        "bbox": [1, 2, 3, 4], "mask": [[0, 10], [20, 5]], "point": [5, 5]
    }  # fmt: skip
    assert read_trial(write(tmp_path, raw)).low_actions[1].object_id == APPLE


def test_test_split_trial_has_no_plan(tmp_path: Path) -> None:
    raw = toy_trial_json()
    for key in ("plan", "task_type", "pddl_params"):
        del raw[key]
    trial = read_trial(write(tmp_path, raw))
    assert not trial.has_plan and trial.task_type is None and len(trial.annotations) == 2


def test_truncated_json_names_the_file(tmp_path: Path) -> None:
    path = write(tmp_path, json.dumps(toy_trial_json())[:500])
    with pytest.raises(TrialError, match=r"traj_data\.json: not valid JSON"):
        read_trial(path)


def test_missing_field_is_named(tmp_path: Path) -> None:
    raw = toy_trial_json()
    del raw["scene"]["init_action"]["horizon"]
    path = write(tmp_path, raw)
    with pytest.raises(TrialError, match=r"traj_data\.json: scene\.init_action\.horizon: missing"):
        read_trial(path)


def test_unknown_object_type_is_named(tmp_path: Path) -> None:
    raw = toy_trial_json()
    raw["plan"]["low_actions"][1]["api_action"]["objectId"] = "Unicorn|+00.00|+00.95|+00.75"
    with pytest.raises(
        TrialError,
        match=r"plan\.low_actions\[1\]\.api_action\.objectId: unknown object type 'Unicorn'",
    ):
        read_trial(write(tmp_path, raw))
    raw = toy_trial_json()
    raw["scene"]["object_poses"][2]["objectName"] = "Dragon_12ab"
    with pytest.raises(
        TrialError, match=r"scene\.object_poses\[2\]\.objectName: unknown object type 'Dragon'"
    ):
        read_trial(write(tmp_path / "b", raw))


def test_wrong_type_and_bad_plan(tmp_path: Path) -> None:
    raw = toy_trial_json()
    raw["scene"]["init_action"]["x"] = "zero"
    with pytest.raises(TrialError, match=r"scene\.init_action\.x: expected float, found str"):
        read_trial(write(tmp_path, raw))
    raw = toy_trial_json()
    raw["plan"]["low_actions"][0]["high_idx"] = 4
    with pytest.raises(TrialError, match=r"plan\.low_actions: high_idx"):
        read_trial(write(tmp_path / "b", raw))
    raw = toy_trial_json()
    raw["task_type"] = "juggle"
    with pytest.raises(TrialError, match="task_type: unknown task type 'juggle'"):
        read_trial(write(tmp_path / "c", raw))


def test_root_resolution(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("SLHSP_ALFRED", raising=False)
    with pytest.raises(AlfredDataError, match="--alfred-root"):
        resolve_root(None)
    with pytest.raises(AlfredDataError, match="not an ALFRED data root"):
        resolve_root(tmp_path)
    (tmp_path / "json_2.1.0" / "train").mkdir(parents=True)
    monkeypatch.setenv("SLHSP_ALFRED", str(tmp_path))
    assert resolve_root(None) == tmp_path
    assert list_trials(tmp_path, "train") == []
    with pytest.raises(AlfredDataError, match="unknown split"):
        list_trials(tmp_path, "training")


@pytest.mark.alfred
def test_reads_every_real_trial_of_valid_unseen(alfred_root: Path) -> None:
    refs = list_trials(alfred_root, "valid_unseen")
    assert len(refs) == 255
    trials = [read_trial(ref.path(alfred_root), ref) for ref in refs]
    assert sum(len(t.annotations) for t in trials) == 821
    assert all(t.has_plan and t.subgoals for t in trials)
    tests = list_trials(alfred_root, "tests_unseen")[:5]
    assert not any(read_trial(r.path(alfred_root), r).has_plan for r in tests)
