"""Goal checks for the 7 ALFRED task types and subgoal checks for the 8 subgoal kinds.

Types are matched exactly, by class id (ALFRED's own checker matches names as substrings, so
that "Pot" also matches "Potato"; this one does not). "In R" means directly inside or on an
object of class R (the object is not held). For sliced tasks (``object_sliced``) the target is
the piece class (``AppleSliced`` for Apple).

Task goals (from ``pddl_params``: object O, parent P, movable receptacle M, toggle L):

- pick_and_place_simple: some O is in a P.
- pick_two_obj_and_place: one P holds two different O.
- look_at_obj_in_light: the agent holds an O and an L that is on is in view.
- pick_heat_then_place_in_recep: some hot O is in a P.
- pick_cool_then_place_in_recep: some cold O is in a P.
- pick_clean_then_place_in_recep: some clean O is in a P.
- pick_and_place_with_movable_recep: some O is in an M that is in a P.

Subgoal checks, armed on the state at the start of the subgoal (``SubgoalCheck``); each names
the class it acts on (from the plan: the object picked, put, heated, ...):

- GotoLocation X: an X (or a piece of a sliced X) is in reach, or the agent stands at the
  subgoal's planned location (cell and rotation).
- PickupObject O: the agent holds an O.
- PutObject O into R: more O are in an R than when armed.
- HeatObject / CoolObject / CleanObject O: the agent holds an O that is hot / cold / clean
  (the expert's segments end with the object back in hand).
- SliceObject O: at least k more O have been sliced than when armed (k = number of consecutive
  SliceObject subgoals the check covers; ALFRED annotators describe two slices as one step).
- ToggleObject L: more L are on than when armed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from slhsp.envs.alfred.objects import CLASS_ID, SLICES
from slhsp.envs.alfred.state import CLEAN, COLD, HOT, ON, State
from slhsp.envs.alfred.trial import PddlParams, Subgoal

_STATE_FLAG = {"HeatObject": HOT, "CoolObject": COLD, "CleanObject": CLEAN}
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


def count_inside(state: State, object_class: int, receptacle_class: int) -> int:
    """How many objects of ``object_class`` lie directly in one of ``receptacle_class``."""
    return int(_inside(state, _of_class(state, object_class), receptacle_class).size)


def goal_satisfied(state: State, task_type: str, pddl: PddlParams) -> bool:
    """Whether ``state`` meets the goal of a ``task_type`` task with parameters ``pddl``."""
    target = target_class(pddl)
    objects = _of_class(state, target)
    if task_type == "look_at_obj_in_light":
        if state.held < 0 or int(state.classes[state.held]) != target:
            return False
        lamp = CLASS_ID[pddl.toggle_target]
        view = state.view()
        seen = np.concatenate((view.objects, view.reach))
        return bool(np.any((state.classes[seen] == lamp) & (state.flags[seen, ON] == 1)))
    parent = CLASS_ID[pddl.parent_target]
    if task_type == "pick_and_place_with_movable_recep":
        mrecep = CLASS_ID[pddl.mrecep_target]
        containers = state.parent[_inside(state, objects, mrecep)]
        return _inside(state, containers, parent).size > 0
    placed = _inside(state, objects, parent)
    if task_type == "pick_two_obj_and_place":
        if placed.size < 2:
            return False
        return bool(np.bincount(state.parent[placed]).max() >= 2)
    if task_type in _PLACE_FLAG:
        return bool(np.any(state.flags[placed, _PLACE_FLAG[task_type]]))
    if task_type == "pick_and_place_simple":
        return placed.size > 0
    raise ValueError(f"unknown task type {task_type!r}")


def _sliced_count(state: State, class_id: int) -> int:
    return sum(
        1
        for whole in state.pieces
        if int(state.classes[whole]) == class_id and not state.active[whole]
    )


def _on_count(state: State, class_id: int) -> int:
    objects = _of_class(state, class_id)
    return int(state.flags[objects, ON].sum())


@dataclass(frozen=True)
class SubgoalCheck:
    """The success condition of one subtask (one or more consecutive plan subgoals), armed on
    the state at its start."""

    subgoals: tuple[Subgoal, ...]
    baseline: tuple[int, ...]

    @classmethod
    def arm(cls, state: State, subgoals: Sequence[Subgoal]) -> SubgoalCheck:
        """Record what the conditions compare against (counts at the start)."""
        return cls(tuple(subgoals), tuple(_count(state, s) for s in subgoals))

    def done(self, state: State) -> bool:
        """Whether every covered subgoal's condition holds now."""
        slices: dict[int, int] = {}
        for subgoal, base in zip(self.subgoals, self.baseline, strict=True):
            if subgoal.kind == "SliceObject":
                target = CLASS_ID[subgoal.target]
                slices[target] = slices.get(target, base) + 1
                continue
            if not _holds(state, subgoal, base):
                return False
        return all(_sliced_count(state, c) >= need for c, need in slices.items())


def _count(state: State, subgoal: Subgoal) -> int:
    target = CLASS_ID[subgoal.target]
    if subgoal.kind == "PutObject" and subgoal.receptacle:
        return count_inside(state, target, CLASS_ID[subgoal.receptacle])
    if subgoal.kind == "SliceObject":
        return _sliced_count(state, target)
    if subgoal.kind == "ToggleObject":
        return _on_count(state, target)
    return 0


def _holds(state: State, subgoal: Subgoal, base: int) -> bool:
    target = CLASS_ID[subgoal.target]
    kind = subgoal.kind
    if kind == "GotoLocation":
        reach_classes = state.classes[state.view().reach]
        piece = CLASS_ID[SLICES[subgoal.target][0]] if subgoal.target in SLICES else target
        if np.any((reach_classes == target) | (reach_classes == piece)):
            return True
        if subgoal.location is None:
            return False
        gx, gz, rotation, _ = subgoal.location
        return state.cell == state.scene.cell_of(gx, gz) and state.rotation == rotation
    if kind == "PickupObject":
        return state.held >= 0 and int(state.classes[state.held]) == target
    if kind == "PutObject":
        if not subgoal.receptacle:
            return False
        return count_inside(state, target, CLASS_ID[subgoal.receptacle]) > base
    if kind in _STATE_FLAG:
        held = state.held
        return (
            held >= 0
            and int(state.classes[held]) == target
            and bool(state.flags[held, _STATE_FLAG[kind]])
        )
    if kind == "ToggleObject":
        return _on_count(state, target) > base
    raise ValueError(f"unknown subgoal kind {kind!r}")
