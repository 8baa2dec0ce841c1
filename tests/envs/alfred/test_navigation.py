"""The navigators: to the expert's target pose, and to what the next instruction acts on."""

from __future__ import annotations

import numpy as np
import pytest

from slhsp.envs.alfred.actions import PICKUP, PUT, execute
from slhsp.envs.alfred.env import AlfredEnv
from slhsp.envs.alfred.mentions import acted_on, mentioned_classes
from slhsp.envs.alfred.navigator import HORIZONS, goal_poses, path_to_pose
from slhsp.envs.alfred.objects import CLASS_ID
from slhsp.envs.alfred.paths import TrialRef
from slhsp.envs.alfred.scene import SceneLibrary
from tests.envs.alfred.conftest import APPLE, TOY_TASK, TOY_TRIAL


def test_instructions_name_what_the_step_acts_on() -> None:
    assert mentioned_classes("Put the apple in the refrigerator.") == ["Apple", "Fridge"]
    assert acted_on("Pick up the alarm clock from the desk").classes == {"AlarmClock"}
    assert acted_on("Pick up the clock from the desk").near == {"Desk"}
    assert acted_on("Heat the mug in the microwave").classes == {"Microwave"}
    assert acted_on("Rinse the lettuce off in the sink").classes == {"SinkBasin"}
    # a put goes to where the agent was sent; a word of two meanings keeps both
    assert acted_on("Put the apple on the middle shelf", destination="Fridge").classes == {"Fridge"}
    assert acted_on("pick up the knife").classes == {"Knife", "ButterKnife"}
    assert acted_on("turn on the lamp", present={"FloorLamp"}).classes == {"FloorLamp"}
    assert acted_on("walk over there") is None


@pytest.fixture
def env(toy_library: SceneLibrary) -> AlfredEnv:
    env = AlfredEnv(toy_library, navigator="pose")
    env.reset_trial(TrialRef("train", TOY_TASK, TOY_TRIAL))
    return env


def test_the_pose_navigator_goes_to_the_expert_target_pose(env: AlfredEnv) -> None:
    goto = env.trial.subgoals[0]
    path = env.navigate("Go to the counter")
    assert path is not None
    for action, argument in path:
        env.step(action, argument)
    state = env.state
    gx, gz, rotation, horizon = goto.location  # type: ignore[misc]
    assert (state.cell, state.rotation, state.horizon) == (
        state.scene.cell_of(gx, gz), rotation, horizon,
    )  # fmt: skip
    assert path_to_pose(state, goto.location) == []  # type: ignore[arg-type]
    assert env.subgoals_completed() == 1


def test_a_go_to_in_other_words_names_the_class_the_scene_has(env: AlfredEnv) -> None:
    # the annotators' words (and a delexicalised describer's goal words) are read against
    # the scene's classes; a class's own name stays that class
    assert env.is_navigation("Go to the kitchen counter")
    assert env.navigate("Go to the kitchen counter") == env.navigate("Go to the counter")
    assert env.navigation_refusal("Go to the lamp") == "absent"


def test_the_scene_navigator_marks_the_instance_for_the_interaction(
    toy_library: SceneLibrary,
) -> None:
    env = AlfredEnv(toy_library, navigator="scene")
    env.reset_trial(TrialRef("train", TOY_TASK, TOY_TRIAL))
    path = env.navigate("Go to the counter", "Pick up the apple on the counter.")
    assert path is not None
    assert [env.state.ids[i] for i in env.state.preferred][:1] == [APPLE]
    for action, argument in path:
        env.step(action, argument)
    assert env.step(PICKUP, CLASS_ID["Apple"]).success


def test_an_aim_holds_only_while_the_object_is_as_moved_as_when_the_expert_aimed(
    env: AlfredEnv,
) -> None:
    state = env.state
    apple = state.index_of[APPLE]
    apple_class = {CLASS_ID["Apple"]}
    before = goal_poses(state, apple_class)
    cell, rotation, h = (int(i) for i in np.argwhere(~before)[0])
    far = (cell, rotation, HORIZONS[h])  # a pose from which the apple is out of reach
    state.scene.aims[far] = ((APPLE, False),)
    try:
        assert goal_poses(state, apple_class)[cell, rotation, h]
        execute(state, PICKUP, CLASS_ID["Apple"])
        execute(state, PUT, CLASS_ID["CounterTop"])
        assert state.moved[apple]
        assert not goal_poses(state, apple_class)[cell, rotation, h]
    finally:
        del state.scene.aims[far]


def test_a_go_to_of_a_class_the_scene_lacks_goes_where_the_next_step_acts(
    toy_library: SceneLibrary,
) -> None:
    # "Go to the desk lamp" before "Turn on the lamp" in a room with a floor lamp: the Go to
    # names nothing here, so the next instruction alone says what to have in reach
    env = AlfredEnv(toy_library, navigator="pose")
    env.reset_trial(TrialRef("train", TOY_TASK, TOY_TRIAL))
    assert env.navigation_refusal("Go to the bathtub") == "absent"
    assert env.navigate("Go to the bathtub") is None
    path = env.navigate("Go to the bathtub", "Clean the apple.")
    assert path is not None
    assert env.state.ids[env.state.preferred[0]].startswith("Sink")
