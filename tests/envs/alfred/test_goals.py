"""Goal checks (exact type matching) and subgoal checks."""

from __future__ import annotations

from dataclasses import replace

from slhsp.envs.alfred.actions import MOVE_AHEAD, PICKUP, PUT, SLICE, execute
from slhsp.envs.alfred.env import AlfredEnv
from slhsp.envs.alfred.goals import SubgoalCheck, goal_satisfied
from slhsp.envs.alfred.objects import CLASS_ID
from slhsp.envs.alfred.paths import TrialRef
from slhsp.envs.alfred.scene import SceneLibrary
from slhsp.envs.alfred.state import HOT
from slhsp.envs.alfred.trial import PddlParams, Subgoal
from tests.envs.alfred.conftest import APPLE, TOY_TASK, TOY_TRIAL

C = CLASS_ID


def ready(library: SceneLibrary) -> AlfredEnv:
    env = AlfredEnv(library)
    env.reset_trial(TrialRef("train", TOY_TASK, TOY_TRIAL))
    execute(env.state, MOVE_AHEAD)
    return env


def pddl(**kwargs: object) -> PddlParams:
    base = dict(object_target="Apple", parent_target="Mug", toggle_target="",
                mrecep_target="", object_sliced=False)  # fmt: skip
    return PddlParams(**{**base, **kwargs})  # type: ignore[arg-type]


def test_place_goals_match_types_exactly(toy_library: SceneLibrary) -> None:
    env = ready(toy_library)
    state = env.state
    assert not goal_satisfied(state, "pick_and_place_simple", pddl())
    execute(state, PICKUP, C["Apple"])
    execute(state, PUT, C["Mug"])
    assert goal_satisfied(state, "pick_and_place_simple", pddl())
    # "Pot" must not match the Potato, nor "Mug" a MugX: exact class ids only
    assert not goal_satisfied(state, "pick_and_place_simple", pddl(object_target="Pot"))
    assert not goal_satisfied(state, "pick_heat_then_place_in_recep", pddl())
    state.flags[state.index_of[APPLE], HOT] = 1
    assert goal_satisfied(state, "pick_heat_then_place_in_recep", pddl())
    assert not goal_satisfied(state, "pick_two_obj_and_place", pddl())
    movable = "pick_and_place_with_movable_recep"
    assert goal_satisfied(state, movable, pddl(parent_target="CounterTop", mrecep_target="Mug"))
    assert not goal_satisfied(state, movable, pddl(parent_target="Fridge", mrecep_target="Mug"))
    assert not goal_satisfied(state, movable, pddl(parent_target="CounterTop", mrecep_target="Cup"))


def test_sliced_and_two_object_goals(toy_library: SceneLibrary) -> None:
    state = ready(toy_library).state
    execute(state, PICKUP, C["Knife"])
    execute(state, SLICE, C["Potato"])
    sliced = pddl(object_target="Potato", parent_target="CounterTop", object_sliced=True)
    assert goal_satisfied(state, "pick_and_place_simple", sliced)
    assert goal_satisfied(state, "pick_two_obj_and_place", sliced)  # 9 pieces on one counter
    whole = pddl(object_target="Potato", parent_target="CounterTop")
    assert not goal_satisfied(state, "pick_and_place_simple", whole)  # the potato is gone


def test_subgoal_checks(toy_library: SceneLibrary) -> None:
    env = ready(toy_library)
    state = env.state
    pick = Subgoal(1, "PickupObject", ("apple",), "Apple", APPLE)
    put = Subgoal(5, "PutObject", ("apple", "mug"), "Apple", APPLE, "Mug")
    goto = Subgoal(0, "GotoLocation", ("fridge",), "Fridge", location=(-3, 0, 0, 30))
    pick_check, put_check = SubgoalCheck.arm(state, [pick]), SubgoalCheck.arm(state, [put])
    goto_check = SubgoalCheck.arm(state, [goto])
    assert not pick_check.done(state) and not goto_check.done(state)
    execute(state, PICKUP, C["Apple"])
    assert pick_check.done(state) and not put_check.done(state)
    execute(state, PUT, C["Mug"])
    assert put_check.done(state)
    goto_here = replace(goto, target="Mug")
    assert SubgoalCheck.arm(state, [goto_here]).done(state)
    slice_two = Subgoal(7, "SliceObject", ("potato",), "Potato")
    check = SubgoalCheck.arm(state, [slice_two, slice_two])
    execute(state, PICKUP, C["Knife"])
    execute(state, SLICE, C["Potato"])
    assert not check.done(state)  # two slices asked for, one done
    assert SubgoalCheck.arm(state, [slice_two]).done(state) is False
