"""Goal checks and goal conditions of the 7 ALFRED task types.

As ALFRED's ``env/tasks.py``: each task type has a list of goal conditions
(``goal_conditions_met``: how many hold, of how many), the goal is met when all of them hold,
and the goal-condition success (GC) of an episode is the fraction that hold at its end. Types
are matched exactly, by class id (ALFRED's own checker matches names as substrings, so that
"Pot" also matches "Potato"; this one does not). "In R" means directly inside or on an object
of class R (the object is not held). For sliced tasks (``object_sliced``) the target is the
piece class (``AppleSliced`` for Apple), and "a piece exists" is one more condition (two for
pick_two_obj_and_place).

Conditions (from ``pddl_params``: object O, parent P, movable receptacle M, toggle L):

- pick_and_place_simple: some O is in a P.
- pick_two_obj_and_place: one P holds two O (each counts: min(count, 2) of 2).
- look_at_obj_in_light: the agent holds an O; an L that is on is in view.
- pick_heat/cool/clean_then_place_in_recep: some O is in a P; some O is hot / cold / clean;
  some O in a P is hot / cold / clean.
- pick_and_place_with_movable_recep: some O is in an M; some M is in a P; some M that holds
  an O is in a P.

The subgoal checks are ALFRED's too, in :mod:`slhsp.envs.alfred.subgoals`.
"""

from __future__ import annotations

import numpy as np

from slhsp.envs.alfred.objects import CLASS_ID, SLICES
from slhsp.envs.alfred.state import CLEAN, COLD, HOT, ON, State
from slhsp.envs.alfred.trial import PddlParams

_PLACE_FLAG = {
    "pick_heat_then_place_in_recep": HOT,
    "pick_cool_then_place_in_recep": COLD,
    "pick_clean_then_place_in_recep": CLEAN,
}


def target_class(pddl: PddlParams) -> int:
    """Class id of the task's target object (its piece class for sliced tasks)."""
    name = pddl.object_target
    if pddl.object_sliced and name in SLICES:
        name = SLICES[name][0]
    return CLASS_ID[name]


def _of_class(state: State, class_id: int) -> np.ndarray:
    return np.flatnonzero((state.classes == class_id) & state.active)


def _inside(state: State, objects: np.ndarray, class_id: int) -> np.ndarray:
    """The ``objects`` that lie directly in an object of ``class_id`` (not held)."""
    parents = state.parent[objects]
    ok = parents >= 0
    ok[ok] = state.classes[parents[ok]] == class_id
    return objects[ok]


def goal_satisfied(state: State, task_type: str, pddl: PddlParams) -> bool:
    """Whether ``state`` meets the goal of a ``task_type`` task with parameters ``pddl``."""
    met, total = goal_conditions(state, task_type, pddl)
    return met == total


def goal_conditions(state: State, task_type: str, pddl: PddlParams) -> tuple[int, int]:
    """(conditions met, conditions) of the task's goal in ``state`` (ALFRED's GC)."""
    target = target_class(pddl)
    objects = _of_class(state, target)
    met, total = 0, 0
    if pddl.object_sliced:
        need = 2 if task_type == "pick_two_obj_and_place" else 1
        met, total = min(objects.size, need), need
    if task_type == "look_at_obj_in_light":
        held = state.held >= 0 and int(state.classes[state.held]) == target
        lamp = CLASS_ID[pddl.toggle_target]
        view = state.view()
        seen = np.concatenate((view.objects, view.reach))
        lit = bool(np.any((state.classes[seen] == lamp) & (state.flags[seen, ON] == 1)))
        return met + held + lit, total + 2
    parent = CLASS_ID[pddl.parent_target]
    if task_type == "pick_and_place_with_movable_recep":
        mrecep = _of_class(state, CLASS_ID[pddl.mrecep_target])
        holding = np.unique(
            state.parent[_inside(state, objects, int(CLASS_ID[pddl.mrecep_target]))]
        )
        stacked = _inside(state, holding, parent)
        placed = _inside(state, mrecep, parent)
        return met + (holding.size > 0) + (placed.size > 0) + (stacked.size > 0), total + 3
    placed = _inside(state, objects, parent)
    if task_type == "pick_two_obj_and_place":
        most = int(np.bincount(state.parent[placed]).max()) if placed.size else 0
        return met + min(most, 2), total + 2
    if task_type in _PLACE_FLAG:
        flag = _PLACE_FLAG[task_type]
        marked = bool(np.any(state.flags[objects, flag]))
        both = bool(np.any(state.flags[placed, flag]))
        return met + (placed.size > 0) + marked + both, total + 3
    if task_type == "pick_and_place_simple":
        return met + (placed.size > 0), total + 1
    raise ValueError(f"unknown task type {task_type!r}")
