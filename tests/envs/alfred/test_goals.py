"""Goal checks and conditions (exact type matching) and ALFRED's subgoal checks."""

from __future__ import annotations

import pytest

from slhsp.envs.alfred.actions import (
    CLOSE_OBJECT,
    LOOK_DOWN,
    MOVE_AHEAD,
    OPEN_OBJECT,
    PICKUP,
    PUT,
    ROTATE_LEFT,
    ROTATE_RIGHT,
    SLICE,
    TOGGLE_ON,
    execute,
)
from slhsp.envs.alfred.env import AlfredEnv
from slhsp.envs.alfred.goals import goal_conditions, goal_satisfied
from slhsp.envs.alfred.objects import CLASS_ID
from slhsp.envs.alfred.paths import TrialRef
from slhsp.envs.alfred.scene import SceneLibrary
from slhsp.envs.alfred.state import CLEAN, COLD, HOT, ON
from slhsp.envs.alfred.subgoals import ArmedSubgoal, SubgoalProgress
from slhsp.envs.alfred.trial import PddlParams, Subgoal
from tests.envs.alfred.conftest import APPLE, COUNTER, MICROWAVE, TOY_TASK, TOY_TRIAL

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


def test_goal_conditions_count_as_alfred(toy_library: SceneLibrary) -> None:
    state = ready(toy_library).state
    heat = pddl(parent_target="CounterTop")
    assert goal_conditions(state, "pick_heat_then_place_in_recep", heat) == (1, 3)  # on counter
    state.flags[state.index_of[APPLE], HOT] = 1
    assert goal_conditions(state, "pick_heat_then_place_in_recep", heat) == (3, 3)
    assert goal_satisfied(state, "pick_heat_then_place_in_recep", heat)
    sliced = pddl(object_target="Potato", parent_target="CounterTop", object_sliced=True)
    assert goal_conditions(state, "pick_two_obj_and_place", sliced) == (0, 4)
    execute(state, PICKUP, C["Knife"])
    execute(state, SLICE, C["Potato"])
    assert goal_conditions(state, "pick_two_obj_and_place", sliced) == (4, 4)
    movable = pddl(parent_target="CounterTop", mrecep_target="Mug")
    assert goal_conditions(state, "pick_and_place_with_movable_recep", movable) == (1, 3)


def armed(state, subgoal: Subgoal, plan: tuple[Subgoal, ...] = ()) -> ArmedSubgoal:  # type: ignore[no-untyped-def]
    return ArmedSubgoal.of(state, subgoal, plan or (subgoal,))


def test_goto_holds_within_three_actions_of_the_target_pose(toy_library: SceneLibrary) -> None:
    state = ready(toy_library).state  # at grid (0, 0), facing +z, horizon 30
    here = Subgoal(0, "GotoLocation", ("countertop",), "CounterTop", location=(0, 0, 0, 30))
    check = armed(state, here)
    assert check.holds(state, MOVE_AHEAD)
    assert not check.holds(state, PICKUP)  # ALFRED checks a Goto after navigation actions only
    two_away = armed(
        state, Subgoal(0, "GotoLocation", ("x",), "CounterTop", location=(0, 0, 2, 30))
    )
    assert two_away.holds(state, MOVE_AHEAD)  # two turns
    assert not armed(
        state, Subgoal(0, "GotoLocation", ("x",), "CounterTop", location=(0, 0, 2, 45))
    ).holds(state, MOVE_AHEAD)  # + a look
    # same class, another pose: the instance-free class check would have passed here
    far = Subgoal(0, "GotoLocation", ("countertop",), "CounterTop", location=(2, -2, 0, 30))
    assert not armed(state, far).holds(state, MOVE_AHEAD)
    execute(state, LOOK_DOWN)
    assert armed(state, here).holds(state, LOOK_DOWN)  # one look away: 1 < 3


def test_pickup_put_heat_toggle_checks_name_instances(toy_library: SceneLibrary) -> None:
    state = ready(toy_library).state
    pick = Subgoal(1, "PickupObject", ("apple",), "Apple", APPLE)
    other = Subgoal(1, "PickupObject", ("apple",), "Apple", "Apple|+09.00|+00.95|+00.75")
    put = Subgoal(5, "PutObject", ("apple", "countertop"), "Apple", APPLE, "CounterTop", COUNTER)
    assert not armed(state, pick).holds(state, PICKUP)
    execute(state, PICKUP, C["Apple"])
    assert armed(state, pick).holds(state, PICKUP) and armed(state, pick).holds(state, OPEN_OBJECT)
    assert not armed(state, pick).holds(state, MOVE_AHEAD)  # not a pickup's action
    assert not armed(state, other).holds(state, PICKUP)  # another instance's id
    assert not armed(state, put).holds(state, PUT)
    execute(state, PUT, C["CounterTop"])
    assert armed(state, put).holds(state, PUT)
    heat = Subgoal(3, "HeatObject", ("apple",), "Apple", APPLE, "Microwave", MICROWAVE)
    assert not armed(state, heat).holds(state, TOGGLE_ON)
    state.flags[state.index_of[APPLE], HOT] = 1
    assert armed(state, heat).holds(state, TOGGLE_ON)
    assert not armed(state, heat).holds(state, SLICE)
    clean = Subgoal(3, "CleanObject", ("apple",), "Apple", APPLE, "SinkBasin", "Sink|x|SinkBasin")
    assert not armed(state, clean).holds(state, TOGGLE_ON)
    state.flags[state.index_of[APPLE], CLEAN] = 1
    assert armed(state, clean).holds(state, TOGGLE_ON) and armed(state, clean).holds(state, PUT)
    assert not armed(state, clean).holds(state, OPEN_OBJECT)  # not one of Clean's actions
    toggle = Subgoal(3, "ToggleObject", ("microwave",), "Microwave", MICROWAVE)
    assert not armed(state, toggle).holds(state, TOGGLE_ON)
    state.flags[state.index_of[MICROWAVE], ON] = 1
    assert armed(state, toggle).holds(state, TOGGLE_ON)


def test_cool_completes_on_the_pickup_and_slices_stand_for_each_other(
    toy_library: SceneLibrary,
) -> None:
    state = ready(toy_library).state
    cool = Subgoal(2, "CoolObject", ("apple",), "Apple", APPLE, "Fridge", "Fridge|x")
    execute(state, PICKUP, C["Apple"])
    state.flags[state.index_of[APPLE], COLD] = 1
    assert armed(state, cool).holds(state, PICKUP)
    assert not armed(state, cool).holds(state, CLOSE_OBJECT)  # ALFRED: done on the pickup
    execute(state, PUT, C["CounterTop"])
    execute(state, PICKUP, C["Knife"])
    potato = next(i for i in state.pieces if state.classes[i] == C["Potato"])
    whole = state.ids[potato]
    sliced = Subgoal(3, "SliceObject", ("potato",), "Potato", whole)
    assert not armed(state, sliced).holds(state, SLICE)
    execute(state, SLICE, C["Potato"])
    assert armed(state, sliced).holds(state, SLICE)
    execute(state, PUT, C["CounterTop"])
    # the pieces lie where they were cut: none is put there yet, as none was carried
    piece_id = f"{whole}|PotatoSliced_1"
    counter = state.ids[int(state.parent[state.pieces[potato][0]])]
    put_piece = Subgoal(
        5, "PutObject", ("potato",), "PotatoSliced", piece_id, "CounterTop", counter
    )
    assert not armed(state, put_piece).holds(state, PUT)
    # the plan picks piece 1; the agent may take any piece of the same potato
    pick_piece = Subgoal(4, "PickupObject", ("potato",), "PotatoSliced", piece_id)
    execute(state, PICKUP, C["PotatoSliced"])
    assert state.held >= 0 and state.ids[state.held] != piece_id
    assert armed(state, pick_piece).holds(state, PICKUP)
    execute(state, PUT, C["CounterTop"])  # a piece it carried: put
    assert armed(state, put_piece).holds(state, PUT)


def test_progress_advances_one_subgoal_at_a_time_in_plan_order(toy_library: SceneLibrary) -> None:
    env = AlfredEnv(toy_library)
    env.reset_trial(TrialRef("train", TOY_TASK, TOY_TRIAL))
    assert env.subgoals_completed() == 0
    env.step(ROTATE_RIGHT)
    env.step(ROTATE_LEFT)  # back at the start pose, one cell from the counter's target pose
    assert env.subgoals_completed() == 1
    assert not env.step(PUT, C["CounterTop"]).success  # hands empty: nothing completes
    assert env.subgoals_completed() == 1
    env.step(PICKUP, C["Apple"])
    assert env.subgoals_completed() == 2
    assert env.step(PUT, C["CounterTop"]).success  # the plan's last subgoal, but not the current
    assert env.subgoals_completed() == 2
    progress = SubgoalProgress(env.state, env.trial.subgoals, first=5, last=5)
    assert progress.current is not None and progress.current.kind == "PutObject"
    assert not progress.update(env.state, PICKUP) and not progress.done


def test_pose_free_progress_passes_a_go_to_once_the_subgoal_after_it_holds(
    toy_library: SceneLibrary,
) -> None:
    env = AlfredEnv(toy_library)
    env.reset_trial(TrialRef("train", TOY_TASK, TOY_TRIAL))
    assert [s.kind for s in env.trial.subgoals[:2]] == ["GotoLocation", "PickupObject"]
    assert env.step(PICKUP, C["Apple"]).success  # in reach without a navigation step
    assert env.subgoals_completed() == 0  # ALFRED: the Go to never held
    assert env.subgoals_completed(pose_free=True) == 2
    assert not env.step(PUT, C["Fridge"]).success  # nothing holds: neither index moves
    assert env.subgoals_completed(pose_free=True) == 2 and env.subgoals_completed() == 0


@pytest.mark.parametrize("kind", ["GotoLocation", "PickupObject", "PutObject", "HeatObject"])
def test_expert_completes_each_subgoal_of_the_toy_trial(
    toy_library: SceneLibrary, kind: str
) -> None:
    env = AlfredEnv(toy_library)
    env.reset_trial(TrialRef("train", TOY_TASK, TOY_TRIAL))
    from slhsp.envs.alfred.replay import replay_trial

    replay = replay_trial(toy_library.scene("FloorPlan999"), env.trial)
    assert replay.plan_completed and replay.goal
    assert all(ok for k, ok in replay.subgoals if k == kind)
