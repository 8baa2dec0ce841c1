"""The symbolic ALFRED observation in words (a grounded describer's summary)."""

from __future__ import annotations

from slhsp.envs.alfred.actions import MOVE_AHEAD, PICKUP, ROTATE_LEFT, execute
from slhsp.envs.alfred.objects import CLASS_ID, human_name
from slhsp.envs.alfred.observed import read_observation
from slhsp.envs.alfred.scene import SceneLibrary
from slhsp.envs.alfred.spec import ALFRED, ALFRED_FEATURES
from tests.envs.alfred.test_view import start


def test_seen_objects_held_object_and_failed_actions_in_words(toy_library: SceneLibrary) -> None:
    env = start(toy_library)
    execute(env.state, MOVE_AHEAD)
    seen = read_observation(env.observation())
    counter = human_name("CounterTop")
    assert f"{human_name('Apple')} on {counter}" in seen.objects and counter not in seen.objects
    assert seen.holding is None and not seen.failed
    assert env.step(PICKUP, CLASS_ID["Apple"]).success
    held = read_observation(env.observation())
    assert held.holding == human_name("Apple") and not held.failed
    failed = read_observation(env.step(PICKUP, CLASS_ID["Mug"]).observation)
    assert failed.failed and failed.holding == human_name("Apple")
    execute(env.state, ROTATE_LEFT)
    assert all(" on " in w for w in read_observation(env.observation()).objects)


def test_only_the_symbolic_env_reads_observations_in_words() -> None:
    assert ALFRED.read_observation is read_observation
    assert ALFRED_FEATURES.read_observation is None
