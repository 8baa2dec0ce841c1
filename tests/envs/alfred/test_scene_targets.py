"""The scene navigator's reading of the next instruction (verbs, the destination, annotators'
words) and the instances and companions it chooses from the scene."""

from __future__ import annotations

import pytest

from slhsp.envs.alfred.actions import PICKUP, PUT, SLICE
from slhsp.envs.alfred.env import AlfredEnv
from slhsp.envs.alfred.geometry import relative
from slhsp.envs.alfred.mentions import CLEAN, PICK, SWITCH, acted_on, mentioned_classes
from slhsp.envs.alfred.mentions import PUT as PUT_KIND
from slhsp.envs.alfred.mentions import SLICE as SLICE_KIND
from slhsp.envs.alfred.navigator import instance_poses, path_to_instances, shortest_path
from slhsp.envs.alfred.objects import CLASS_ID, CLASSES
from slhsp.envs.alfred.paths import TrialRef
from slhsp.envs.alfred.scene import SceneLibrary
from slhsp.envs.alfred.view import MOVABLE_REACH
from tests.envs.alfred.conftest import APPLE, MICROWAVE, TOY_TASK, TOY_TRIAL


def test_words_in_a_verbs_place_only_are_verbs() -> None:
    # "set of keys", "the heated potato", "the light blue book", "above the microwave"
    keys = acted_on("Pick up the set of keys from the chair.", destination="ArmChair")
    assert (keys.classes, keys.kind, keys.near) == ({"KeyChain"}, PICK, {"ArmChair"})
    heated = acted_on("Put the heated potato in the garbage can.", destination="GarbageCan")
    assert (heated.classes, heated.kind) == ({"GarbageCan"}, PUT_KIND)
    assert acted_on("Take the bowl out of the cabinet above the microwave.").classes == {"Bowl"}
    assert acted_on("pick up the light blue book on the bed").classes == {"Book"}
    # the first verb decides: a pickup, then a put, is a pickup
    assert acted_on("Pick up the fork and put it in the sink.").classes == {"Fork"}
    assert acted_on("Microwave the potato.").classes == {"Microwave"}


def test_the_destination_says_what_the_step_acts_on() -> None:
    lamp = acted_on("Turn off the lamp and look at the keys.", destination="FloorLamp")
    assert (lamp.classes, lamp.kind) == ({"FloorLamp"}, SWITCH)
    # sent to a movable object: that object, whatever the words say
    cup = acted_on("grab the bowl and the spoon by the sink", destination="Cup")
    assert (cup.classes, cup.kind) == ({"Cup"}, PICK)
    # sent to an appliance: the appliance, unless the step picks something up
    sink = acted_on("put the spoon in the sink, turn on the water", destination="SinkBasin")
    assert sink.classes == {"SinkBasin"}
    assert acted_on("Rinse the mug.", destination="SinkBasin").kind == CLEAN
    taken = acted_on("Take the apple out of the fridge.", destination="Fridge")
    assert (taken.classes, taken.near) == ({"Apple"}, {"Fridge"})


def test_what_is_in_hand_is_not_picked_up_again() -> None:
    cut = acted_on("Take the knife and slice the apple.", destination="CounterTop", held="Knife")
    assert (cut.classes, cut.kind) == ({"Apple"}, SLICE_KIND)
    # no verb left with full hands: a put where the agent was sent
    put = acted_on("Walk over to the other side of the room.", destination="Bed", held="Laptop")
    assert (put.classes, put.kind) == ({"Bed"}, PUT_KIND)


def test_annotators_words_pieces_and_landmarks() -> None:
    assert mentioned_classes("grab the cushion, the skillet and the smartphone") == [
        "Pillow", "Pan", "CellPhone",
    ]  # fmt: skip
    piece = acted_on("Pick up a piece of apple on the counter.")
    assert (piece.classes, piece.pieces) == ({"Apple"}, True)
    assert not acted_on("Pick up the apple.").pieces
    # a word's other meaning: where the scene lacks its class, and as an alternative
    assert acted_on("Pick up the pan.", present={"Pot", "CounterTop"}).classes == {"Pot"}
    assert "Pot" in acted_on("Pick up the pan.").also
    # a word of two meanings, singled out by the other words
    assert acted_on("pick up the knife with the yellow handle").classes == {"Knife"}
    assert acted_on("pick up the silver knife").classes == {"ButterKnife"}
    assert acted_on("pick up the knife").classes == {"Knife", "ButterKnife"}
    assert acted_on("Pick up the knife next to the apple.").beside == {"Apple"}


@pytest.fixture
def env(toy_library: SceneLibrary) -> AlfredEnv:
    env = AlfredEnv(toy_library, navigator="scene")
    env.reset_trial(TrialRef("train", TOY_TASK, TOY_TRIAL))
    return env


def _go(env: AlfredEnv, target: str, following: str) -> list[str]:
    path = env.navigate(target, following)
    assert path is not None
    preferred = [env.state.ids[i] for i in env.state.preferred]
    for action, argument in path:
        env.step(action, argument)
    return preferred


def test_the_object_in_hand_stays_preferred_through_a_heat(env: AlfredEnv) -> None:
    _go(env, "Go to the counter", "Pick up the apple.")
    assert env.step(PICKUP, CLASS_ID["Apple"]).success
    preferred = _go(env, "Go to the microwave", "Heat the apple in the microwave.")
    assert preferred[0] == MICROWAVE and APPLE in preferred


def test_a_pickup_after_a_slice_means_a_piece(env: AlfredEnv) -> None:
    _go(env, "Go to the counter", "Pick up the knife.")
    assert env.step(PICKUP, CLASS_ID["Knife"]).success
    _go(env, "Go to the apple", "Slice the apple.")
    assert env.step(SLICE, CLASS_ID["Apple"]).success
    _go(env, "Go to the counter", "Put the knife on the counter.")
    assert env.step(PUT, CLASS_ID["CounterTop"]).success
    preferred = _go(env, "Go to the counter", "Pick up the apple.")
    state = env.state
    assert CLASSES[int(state.classes[state.index_of[preferred[0]]])] == "AppleSliced"
    assert env.step(PICKUP, CLASS_ID["AppleSliced"]).success


def test_a_path_to_an_instance_says_which_companion_is_in_reach(env: AlfredEnv) -> None:
    state = env.state
    basin, faucet = next(iter(state.faucet_of.items()))
    found = path_to_instances(state, [basin], {basin: [faucet]})
    assert found is not None
    _, chosen, companion = found
    assert (chosen, companion) == (basin, faucet)
    _, _, none = path_to_instances(state, [basin]) or ([], -1, -1)
    assert none is None


def test_a_path_to_an_instance_prefers_to_stand_as_close_as_the_expert(env: AlfredEnv) -> None:
    state = env.state
    apple = state.index_of[APPLE]
    nearest = shortest_path(state, {int(state.classes[apple])})  # anywhere in reach: the edge
    assert nearest is not None
    found = path_to_instances(state, [apple])
    assert found is not None and found[1] == apple
    for action in found[0]:
        assert env.step(action).success
    x, z = state.agent_xz
    distance = float(relative(x, z, state.rotation, state.camera_y, state.positions[[apple]])[0][0])
    assert distance <= 0.75 < MOVABLE_REACH
    assert len(found[0]) >= len(nearest)  # never shorter than the path to the nearest pose in reach
    assert instance_poses(state, apple)[state.cell, state.rotation].any()  # still in reach
