"""Fixtures: a tiny hand-made ALFRED data root (no real data needed) and the real data's library.

The toy floor plan 999 is a 5 x 4 grid of cells with a counter ahead of the start, a microwave
to the right, a fridge to the left, and a sink with its faucet behind. Its one trial heats an
apple in the microwave and puts it on the counter (the expert's low actions below).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from slhsp.envs.alfred.scene import SceneLibrary

TOY_TASK = "pick_heat_then_place_in_recep-Apple-None-CounterTop-999"
TOY_TRIAL = "trial_T20990101_000000_000001"
STATICS = {
    "CounterTop|+00.00|+00.90|+01.00": [0.0, 0.0, 0, 30],
    "Microwave|+00.75|+00.90|+00.00": [0.0, 0.0, 90, 30],
    "Fridge|-00.75|+00.00|+00.00": [0.0, 0.0, 270, 30],
    "Sink|+00.00|+00.90|-00.75|SinkBasin": [0.0, -0.25, 180, 30],
    "Faucet|+00.00|+01.00|-00.95": [0.0, -0.25, 180, 30],
    "Cabinet|+00.50|+00.40|+01.00": [0.25, 0.0, 0, 45],
}
POSES = [
    ("Apple_a1", (0.0, 0.95, 0.75)),
    ("Mug_m1", (0.25, 0.95, 0.95)),
    ("Knife_k1", (-0.25, 0.95, 0.9)),
    ("Bowl_b1", (-0.3, 0.95, 0.7)),
    ("Tomato_t1", (-0.3, 1.0, 0.72)),
    ("Potato_p1", (0.2, 0.95, 0.7)),
]
APPLE = "Apple|+00.00|+00.95|+00.75"
MICROWAVE = "Microwave|+00.75|+00.90|+00.00"
COUNTER = "CounterTop|+00.00|+00.90|+01.00"


def _low(action: str, high: int, object_id: str | None = None, receptacle: str | None = None):
    api: dict[str, Any] = {"action": action}
    if object_id:
        api["objectId"] = object_id
    if receptacle:
        api["receptacleObjectId"] = receptacle
    return {"api_action": api, "discrete_action": {"action": action, "args": {}}, "high_idx": high}


def toy_trial_json() -> dict[str, Any]:
    """The toy trial's traj_data.json content."""
    low = [
        _low("MoveAhead", 0),
        _low("PickupObject", 1, APPLE),
        _low("RotateRight", 2),
        _low("OpenObject", 3, MICROWAVE),
        _low("PutObject", 3, APPLE, MICROWAVE),
        _low("CloseObject", 3, MICROWAVE),
        _low("ToggleObjectOn", 3, MICROWAVE),
        _low("ToggleObjectOff", 3, MICROWAVE),
        _low("OpenObject", 3, MICROWAVE),
        _low("PickupObject", 3, APPLE),
        _low("CloseObject", 3, MICROWAVE),
        _low("RotateLeft", 4),
        _low("PutObject", 5, APPLE, COUNTER),
    ]
    counter_box = ["CounterTop", [0.0, 0.0, 4.0, 4.0, 3.6, 3.6]]
    high = [
        {"discrete_action": {"action": "GotoLocation", "args": ["countertop"]}, "high_idx": 0,
         "planner_action": {"action": "GotoLocation", "location": "loc|0|0|0|30"}},
        {"discrete_action": {"action": "PickupObject", "args": ["apple"]}, "high_idx": 1,
         "planner_action": {"action": "PickupObject", "objectId": APPLE,
                            "coordinateReceptacleObjectId": counter_box}},
        {"discrete_action": {"action": "GotoLocation", "args": ["microwave"]}, "high_idx": 2,
         "planner_action": {"action": "GotoLocation", "location": "loc|0|0|1|30"}},
        {"discrete_action": {"action": "HeatObject", "args": ["apple"]}, "high_idx": 3,
         "planner_action": {"action": "HeatObject", "objectId": MICROWAVE}},
        {"discrete_action": {"action": "GotoLocation", "args": ["countertop"]}, "high_idx": 4,
         "planner_action": {"action": "GotoLocation", "location": "loc|0|0|0|30"}},
        {"discrete_action": {"action": "PutObject", "args": ["apple", "countertop"]},
         "high_idx": 5, "planner_action": {"action": "PutObject", "objectId": APPLE,
                                           "receptacleObjectId": COUNTER}},
        {"discrete_action": {"action": "NoOp", "args": []}, "high_idx": 6,
         "planner_action": {"action": "End", "value": 1}},
    ]  # fmt: skip
    poses = [
        {"objectName": name, "position": dict(zip("xyz", xyz, strict=True)),
         "rotation": {"x": 0.0, "y": 0.0, "z": 0.0}}
        for name, xyz in POSES
    ]  # fmt: skip
    descs = [
        "Walk to the counter.",
        "Pick up the apple.",
        "Turn right to the microwave.",
        "Heat the apple in the microwave.",
        "Turn back to the counter.",
        "Put the apple on the counter.",
    ]
    return {
        "task_id": TOY_TRIAL,
        "task_type": "pick_heat_then_place_in_recep",
        "pddl_params": {"object_target": "Apple", "parent_target": "CounterTop",
                        "toggle_target": "", "mrecep_target": "", "object_sliced": False},
        "scene": {
            "floor_plan": "FloorPlan999", "scene_num": 999, "dirty_and_empty": False,
            "init_action": {"action": "TeleportFull", "x": 0.0, "y": 0.9, "z": -0.25,
                            "rotation": 0, "horizon": 30},
            "object_poses": poses, "object_toggles": [], "random_seed": 1,
        },
        "plan": {"high_pddl": high, "low_actions": low},
        "turk_annotations": {"anns": [
            {"task_desc": "Heat an apple and put it on the counter.", "high_descs": descs},
            {"task_desc": "Put a warm apple on the counter.", "high_descs": descs[:-1]},
        ]},
    }  # fmt: skip


def write_toy_root(root: Path, extra_trials: dict[str, str] | None = None) -> Path:
    """Write the toy data root under ``root``; ``extra_trials`` maps a trial folder name of the
    same task to raw file text (for bad-input tests)."""
    layouts = root / "layouts"
    layouts.mkdir(parents=True, exist_ok=True)
    cells = [(x * 0.25, z * 0.25) for x in range(-2, 3) for z in range(-2, 2)]
    np.save(layouts / "FloorPlan999-layout.npy", np.array(cells, dtype=np.float64))
    (layouts / "FloorPlan999-openable.json").write_text(json.dumps(STATICS))
    (layouts / "FloorPlan999-objects.json").write_text(
        json.dumps(sorted({k.split("|")[0] for k in STATICS}))
    )
    task = root / "json_2.1.0" / "train" / TOY_TASK
    (task / TOY_TRIAL).mkdir(parents=True, exist_ok=True)
    (task / TOY_TRIAL / "traj_data.json").write_text(json.dumps(toy_trial_json()))
    for name, text in (extra_trials or {}).items():
        (task / name).mkdir(parents=True, exist_ok=True)
        (task / name / "traj_data.json").write_text(text)
    for split in ("valid_seen", "valid_unseen"):
        (root / "json_2.1.0" / split).mkdir(parents=True, exist_ok=True)
    return root


@pytest.fixture
def toy_root(tmp_path: Path) -> Path:
    """A tiny ALFRED data root with one good trial (floor plan 999)."""
    return write_toy_root(tmp_path / "alfred")


@pytest.fixture
def toy_library(toy_root: Path) -> SceneLibrary:
    """A scene library over the toy data root."""
    return SceneLibrary(toy_root)


@pytest.fixture(scope="session")
def library(alfred_root: Path) -> SceneLibrary:
    """A scene library over the real ALFRED data (shared by the session's tests)."""
    return SceneLibrary(alfred_root)
