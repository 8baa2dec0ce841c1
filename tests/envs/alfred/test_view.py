"""The egocentric observation tensor and its text."""

from __future__ import annotations

import numpy as np

from slhsp.envs.alfred.actions import MOVE_AHEAD, PICKUP, ROTATE_LEFT, ROTATE_RIGHT, execute
from slhsp.envs.alfred.env import OBSERVATION_SPEC, AlfredEnv
from slhsp.envs.alfred.objects import CLASS_ID
from slhsp.envs.alfred.paths import TrialRef
from slhsp.envs.alfred.scene import SceneLibrary
from slhsp.envs.alfred.view import FEATURES, ROWS, VOCAB_SIZES, describe
from tests.envs.alfred.conftest import TOY_TASK, TOY_TRIAL


def start(library: SceneLibrary) -> AlfredEnv:
    env = AlfredEnv(library)
    env.reset_trial(TrialRef("train", TOY_TASK, TOY_TRIAL))
    return env


def classes_seen(observation: np.ndarray) -> set[str]:
    from slhsp.envs.alfred.objects import CLASSES

    return {CLASSES[c - 1] for c in observation[1:, 0] if c}


def test_spec_and_bounds(toy_library: SceneLibrary) -> None:
    env = start(toy_library)
    observation = env.observation()
    assert observation.shape == (ROWS, FEATURES) == OBSERVATION_SPEC.shape
    assert observation.dtype == np.uint8 and len(VOCAB_SIZES) == FEATURES <= 16 and ROWS <= 32
    for _ in range(40):
        for action in (MOVE_AHEAD, ROTATE_RIGHT):
            observation = env.step(action).observation
            assert (observation < np.array(VOCAB_SIZES)).all()


def test_only_the_view_cone_is_seen(toy_library: SceneLibrary) -> None:
    env = start(toy_library)
    execute(env.state, MOVE_AHEAD)
    ahead = classes_seen(env.observation())
    assert {"CounterTop", "Apple"} <= ahead and "Fridge" not in ahead and "SinkBasin" not in ahead
    execute(env.state, ROTATE_LEFT)
    left = classes_seen(env.observation())
    assert "Fridge" in left and "SinkBasin" not in left


def test_agent_row_and_reach_flags(toy_library: SceneLibrary) -> None:
    env = start(toy_library)
    execute(env.state, MOVE_AHEAD)
    observation = env.observation()
    assert observation[0, 0] == 0 and observation[0, 1] == 4  # hands empty, horizon 30
    apple_rows = observation[observation[:, 0] == CLASS_ID["Apple"] + 1]
    assert apple_rows.shape[0] == 1 and apple_rows[0, 13] == 1  # in reach
    assert apple_rows[0, 12] == CLASS_ID["CounterTop"] + 1  # on the counter
    assert env.step(PICKUP, CLASS_ID["Apple"]).success
    observation = env.observation()
    assert observation[0, 0] == CLASS_ID["Apple"] + 1
    assert CLASS_ID["Apple"] + 1 not in observation[1:, 0]
    failed = env.step(PICKUP, CLASS_ID["Mug"])
    assert not failed.success and failed.observation[0, 13] == 1


def test_describe(toy_library: SceneLibrary) -> None:
    env = start(toy_library)
    execute(env.state, MOVE_AHEAD)
    text = describe(env.state)
    assert text.startswith("you see: ") and "an apple on the counter ahead at 0.8 m" in text
    assert text.endswith("you hold nothing")
    env.step(PICKUP, CLASS_ID["Apple"])
    assert env.describe().endswith("you hold an apple")
