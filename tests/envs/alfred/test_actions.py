"""The 13 actions and the state rules (README), on the toy floor plan."""

from __future__ import annotations

from pathlib import Path

import pytest

from slhsp.envs.alfred.actions import (
    ACTIONS,
    CLOSE_OBJECT,
    LOOK_DOWN,
    LOOK_UP,
    MOVE_AHEAD,
    OPEN_OBJECT,
    PICKUP,
    PUT,
    ROTATE_LEFT,
    ROTATE_RIGHT,
    SLICE,
    STOP,
    TOGGLE_OFF,
    TOGGLE_ON,
    execute,
)
from slhsp.envs.alfred.env import AlfredEnv
from slhsp.envs.alfred.objects import CLASS_ID
from slhsp.envs.alfred.paths import TrialRef
from slhsp.envs.alfred.scene import SceneLibrary
from slhsp.envs.alfred.state import CLEAN, COLD, FILLED, HOT, ON, OPEN, State
from tests.envs.alfred.conftest import APPLE, MICROWAVE, TOY_TASK, TOY_TRIAL

C = CLASS_ID


@pytest.fixture
def state(toy_library: SceneLibrary) -> State:
    """The toy trial's start, one step ahead (facing the counter with the apple in reach)."""
    env = AlfredEnv(toy_library)
    env.reset_trial(TrialRef("train", TOY_TASK, TOY_TRIAL))
    assert execute(env.state, MOVE_AHEAD) == ""
    return env.state


def index(state: State, object_id: str) -> int:
    return state.index_of[object_id]


def test_action_table_order() -> None:
    assert ACTIONS[0] == "MoveAhead" and ACTIONS[STOP] == "Stop" and len(ACTIONS) == 13


def test_navigation(state: State) -> None:
    assert execute(state, MOVE_AHEAD) == ""  # onto the last row of floor
    cell = state.cell
    assert execute(state, MOVE_AHEAD).startswith("blocked")  # the counter is not floor
    assert state.cell == cell
    assert execute(state, ROTATE_RIGHT) == "" and state.rotation == 1
    assert execute(state, ROTATE_LEFT) == "" and state.rotation == 0
    for _ in range(2):
        assert execute(state, LOOK_DOWN) == ""
    assert state.horizon == 60 and execute(state, LOOK_DOWN) == "cannot look further down"
    for _ in range(6):
        assert execute(state, LOOK_UP) == ""
    assert state.horizon == -30 and execute(state, LOOK_UP) == "cannot look further up"


def test_bad_actions_never_raise(state: State) -> None:
    assert execute(state, 99) == "unknown action id 99"
    assert "needs an object class" in execute(state, PICKUP, -1)
    assert "needs an object class" in execute(state, PICKUP, 10_000)
    execute(state, ROTATE_LEFT)
    assert execute(state, PICKUP, C["Fridge"]) == "a fridge cannot be picked up"
    assert execute(state, PICKUP, C["Toilet"]) == "no toilet in reach"


def test_pickup_and_put_rules(state: State) -> None:
    apple, mug = index(state, APPLE), index(state, "Mug|+00.25|+00.95|+00.95")
    assert execute(state, PUT, C["CounterTop"]) == "nothing in hand to put"
    assert execute(state, PICKUP, C["Apple"]) == "" and state.held == apple
    assert execute(state, PICKUP, C["Mug"]).startswith("hands full")
    assert execute(state, PUT, C["Mug"]) == ""  # a mug is a receptacle
    assert state.parent[apple] == mug and state.held == -1
    assert execute(state, PICKUP, C["Mug"]) == ""  # the apple comes with the mug
    assert state.masks()[1][apple]
    assert execute(state, PUT, C["Apple"]) == "no apple in reach"  # it is in hand
    assert execute(state, PUT, C["CounterTop"]) == ""
    assert state.parent[mug] == index(state, "CounterTop|+00.00|+00.90|+01.00")
    assert state.parent[apple] == mug


def test_closed_receptacles(state: State) -> None:
    execute(state, ROTATE_RIGHT)
    microwave = index(state, MICROWAVE)
    execute(state, ROTATE_LEFT)
    assert execute(state, PICKUP, C["Apple"]) == ""
    execute(state, ROTATE_RIGHT)
    assert execute(state, PUT, C["Microwave"]) == "the microwave is closed"
    assert execute(state, CLOSE_OBJECT, C["Microwave"]) == "the microwave is already closed"
    assert execute(state, OPEN_OBJECT, C["Microwave"]) == "" and state.flags[microwave, OPEN]
    assert execute(state, TOGGLE_ON, C["Microwave"]) == "the microwave is open"
    assert execute(state, PUT, C["Microwave"]) == ""
    apple = index(state, APPLE)
    assert execute(state, CLOSE_OBJECT, C["Microwave"]) == ""
    assert state.masks()[0][apple]  # hidden in the closed microwave
    assert execute(state, PICKUP, C["Apple"]) == "no apple in reach"
    assert execute(state, TOGGLE_ON, C["Microwave"]) == "" and state.flags[apple, HOT]
    assert execute(state, TOGGLE_ON, C["Microwave"]) == "the microwave is already on"
    assert execute(state, OPEN_OBJECT, C["Microwave"]) == ""
    assert not state.flags[microwave, ON]  # opening a running microwave stops it
    assert execute(state, PICKUP, C["Apple"]) == ""


def test_fridge_cools_and_faucet_cleans(state: State) -> None:
    assert execute(state, PICKUP, C["Mug"]) == ""
    mug = state.held
    execute(state, ROTATE_LEFT)
    assert execute(state, OPEN_OBJECT, C["Fridge"]) == ""
    assert execute(state, PUT, C["Fridge"]) == ""
    assert execute(state, CLOSE_OBJECT, C["Fridge"]) == "" and state.flags[mug, COLD]
    assert execute(state, OPEN_OBJECT, C["Fridge"]) == ""
    assert execute(state, PICKUP, C["Mug"]) == ""
    execute(state, ROTATE_LEFT)
    assert execute(state, PUT, C["SinkBasin"]) == ""
    assert not state.flags[mug, CLEAN]
    assert execute(state, TOGGLE_ON, C["Faucet"]) == ""
    assert state.flags[mug, CLEAN] and state.flags[mug, FILLED] and state.flags[mug, COLD]
    assert execute(state, TOGGLE_OFF, C["Faucet"]) == ""
    assert execute(state, TOGGLE_OFF, C["Faucet"]) == "the faucet is already off"


def test_slicing(state: State) -> None:
    potato = index(state, "Potato|+00.20|+00.95|+00.70")
    assert execute(state, SLICE, C["Potato"]).startswith("slicing needs a knife")
    assert execute(state, PICKUP, C["Knife"]) == ""
    assert execute(state, SLICE, C["Apple"]) == ""
    assert execute(state, SLICE, C["Mug"]) == "a mug cannot be sliced"
    assert execute(state, SLICE, C["Potato"]) == ""
    assert not state.active[potato]
    pieces = state.pieces[potato]
    assert state.active[list(pieces)].all()
    assert (state.parent[list(pieces)] == index(state, "CounterTop|+00.00|+00.90|+01.00")).all()
    assert execute(state, PUT, C["CounterTop"]) == ""
    assert execute(state, PICKUP, C["PotatoSliced"]) == ""


def test_contents_start_in_their_bowl(state: State) -> None:
    tomato, bowl = (
        index(state, "Tomato|-00.30|+01.00|+00.72"),
        index(state, "Bowl|-00.30|+00.95|+00.70"),
    )
    assert state.parent[tomato] == bowl
    before = state.positions[tomato] - state.positions[bowl]
    assert execute(state, PICKUP, C["Bowl"]) == ""
    execute(state, ROTATE_RIGHT)
    assert execute(state, OPEN_OBJECT, C["Microwave"]) == ""
    assert execute(state, PUT, C["Microwave"]) == ""
    after = state.positions[tomato] - state.positions[bowl]
    assert (abs(after - before) < 1e-9).all()
    assert state.parent[tomato] == bowl and state.parent[bowl] == index(state, MICROWAVE)


def test_affordances_name_what_each_interaction_applies_to() -> None:
    from slhsp.envs.alfred.actions import AFFORDANCES
    from slhsp.envs.alfred.objects import IS_MOVABLE, IS_OPENABLE, IS_RECEPTACLE

    assert AFFORDANCES.shape == (len(ACTIONS), len(IS_MOVABLE))
    assert (AFFORDANCES[PICKUP] == IS_MOVABLE).all() and (AFFORDANCES[PUT] == IS_RECEPTACLE).all()
    assert (AFFORDANCES[OPEN_OBJECT] == IS_OPENABLE).all()
    assert AFFORDANCES[MOVE_AHEAD].all() and AFFORDANCES[STOP].all()  # they name no class
    assert not AFFORDANCES[PICKUP, C["CounterTop"]] and AFFORDANCES[PICKUP, C["Apple"]]
    assert AFFORDANCES[TOGGLE_ON, C["Microwave"]] and AFFORDANCES[SLICE, C["Apple"]]


@pytest.mark.usefixtures("alfred_root")
def test_every_expert_interaction_is_afforded(alfred_root: Path) -> None:
    from slhsp.envs.alfred.actions import AFFORDANCES, INTERACTIONS
    from slhsp.envs.alfred.episodes import build_episodes

    episodes = build_episodes("valid_unseen", alfred_root, limit=120, progress=False).episodes
    pairs = [
        (int(a), int(g))
        for e in episodes
        for a, g in zip(e.actions, e.action_args, strict=True)
        if int(a) in INTERACTIONS
    ]
    assert len(pairs) > 200  # 45,681 on the three splits, every one afforded
    assert all(AFFORDANCES[a, g] for a, g in pairs)
