"""ALFRED's own subgoal checks and its progress through the expert plan.

As ALFRED's ``env/reward.py`` (the ``*Action.get_reward`` done flags) and ``env/tasks.py``
(``BaseTask.transition_reward``): after every step only the *current* subgoal of the expert
plan is checked; when it holds, the index moves on by one. A check holds only when the last
action is one ALFRED accepts for that subgoal kind (a GotoLocation completes after a
navigation action, a PickupObject after Pickup/Open/Close, ...), and it names the instances of
the expert plan:

- GotoLocation: the shortest path from the agent's pose to the subgoal's target pose
  (``planner_action.location``: cell, rotation, horizon) is shorter than
  ``MIN_REACH_DISTANCE`` = 3 actions (``min_reach_distance`` of ALFRED's
  ``models/config/rewards.json``); moves and turns count one each, as do the 15-degree look
  steps between the two horizons. Where the rebuilt floor lacks the target cell (a few poses
  of FloorPlan418 and 321), its nearest cell stands in.
- PickupObject: the agent holds the plan's object.
- PutObject: the plan's object lies directly in the plan's receptacle.
- HeatObject / CoolObject / CleanObject: the object the subgoal puts into the appliance is
  marked heated / cooled / cleaned; a CoolObject completes only on the Pickup that takes the
  cooled object back (as ALFRED's staged cool reward).
- SliceObject: the plan's object is sliced. ToggleObject: the plan's object is on.

Beside ALFRED's index, :class:`SubgoalProgress` keeps a *pose-free* one for diagnosis: there a
GotoLocation also counts as completed when the subgoal after it is completed while it is
current, wherever the agent stood. ALFRED's index stops at the first GotoLocation whose target
pose a navigator did not reach (the ``scene`` navigator goes to its own pose), so under it
every failure would read "GotoLocation"; the pose-free index says which interaction failed.

Slices are the exception ALFRED makes too: any piece of the same whole stands for a piece (one
apple slice for another), so the pieces of one object are one instance here; for a PutObject,
any piece the agent has carried (picked up at least once), as the plan's piece is one its
expert carried. (Any piece at all would count the pieces cut on a table as already put there.)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from slhsp.envs.alfred.actions import (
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
    TOGGLE_OFF,
    TOGGLE_ON,
)
from slhsp.envs.alfred.geometry import HORIZON_STEP
from slhsp.envs.alfred.navigator import location_cell
from slhsp.envs.alfred.objects import SLICED_PARENT, object_class
from slhsp.envs.alfred.state import CLEAN, COLD, HOT, ON, State
from slhsp.envs.alfred.trial import Subgoal

MIN_REACH_DISTANCE = 3
"""A GotoLocation holds when the target pose is fewer than this many actions away."""
NAVIGATION_ACTIONS = frozenset({MOVE_AHEAD, ROTATE_LEFT, ROTATE_RIGHT, LOOK_UP, LOOK_DOWN})
VALID_ACTIONS: dict[str, frozenset[int]] = {
    "GotoLocation": NAVIGATION_ACTIONS,
    "PickupObject": frozenset({PICKUP, OPEN_OBJECT, CLOSE_OBJECT}),
    "PutObject": frozenset({PUT, OPEN_OBJECT, CLOSE_OBJECT}),
    "ToggleObject": frozenset({TOGGLE_ON, TOGGLE_OFF}),
    "SliceObject": frozenset({SLICE, OPEN_OBJECT, CLOSE_OBJECT}),
    "CleanObject": frozenset({PUT, PICKUP, TOGGLE_ON, TOGGLE_OFF}),
    "HeatObject": frozenset({OPEN_OBJECT, CLOSE_OBJECT, PICKUP, PUT, TOGGLE_ON, TOGGLE_OFF}),
    "CoolObject": frozenset({OPEN_OBJECT, CLOSE_OBJECT, PICKUP, PUT}),
}
"""The last actions after which ALFRED checks each subgoal kind (``valid_actions``)."""
_MARK = {"HeatObject": HOT, "CoolObject": COLD, "CleanObject": CLEAN}


def is_piece(object_id: str | None) -> bool:
    """Whether ``object_id`` names a piece of a sliced object ("...|AppleSliced_1")."""
    return bool(object_id) and object_class(object_id) in SLICED_PARENT


def instances(state: State, object_id: str | None) -> np.ndarray:
    """Object slots that count as the plan's ``object_id``: itself, or for a piece every piece
    of the same whole (empty when the id is unknown)."""
    if not object_id:
        return np.zeros(0, dtype=np.int64)
    parts = object_id.split("|")
    if is_piece(object_id):
        whole = state.index_of.get("|".join(parts[:4]), -1)
        if whole in state.pieces:
            return np.asarray(state.pieces[whole], dtype=np.int64)
    index = state.index_of.get(object_id, -1)
    return np.asarray([index] if index >= 0 else [], dtype=np.int64)


def _near_poses(state: State, location: tuple[int, int, int, int]) -> dict[tuple[int, int], int]:
    """(cell, rotation) -> number of moves and turns to the target's (cell, rotation), for the
    poses fewer than ``MIN_REACH_DISTANCE`` away (breadth-first over reversed moves)."""
    gx, gz, rotation, _ = location
    cell = location_cell(state.scene, gx, gz)
    neighbors = state.scene.neighbors
    near = {(cell, rotation): 0}
    frontier = [(cell, rotation)]
    for depth in range(1, MIN_REACH_DISTANCE):
        following = []
        for c, r in frontier:
            before = [(c, (r + 1) % 4), (c, (r - 1) % 4)]  # a RotateLeft / RotateRight away
            before += [(int(p), r) for p in np.flatnonzero(neighbors[:, r] == c)]  # MoveAhead
            for pose in before:
                if pose not in near:
                    near[pose] = depth
                    following.append(pose)
        frontier = following
    return near


@dataclass(frozen=True)
class ArmedSubgoal:
    """One plan subgoal with the object slots and poses its check reads (fixed per trial)."""

    subgoal: Subgoal
    targets: np.ndarray  # slots that count as the plan's object
    receptacles: np.ndarray  # slots that count as the plan's receptacle (PutObject)
    near: dict[tuple[int, int], int]  # GotoLocation: poses near the target pose
    pieces: bool = False  # the targets are the pieces of one sliced whole

    @classmethod
    def of(cls, state: State, subgoal: Subgoal, plan: Sequence[Subgoal]) -> ArmedSubgoal:
        """Resolve ``subgoal`` (one of ``plan``) against the objects of ``state``."""
        target_id = subgoal.target_id
        if subgoal.kind == "HeatObject" or subgoal.kind == "CoolObject":
            later = plan[subgoal.index + 2] if subgoal.index + 2 < len(plan) else None
            if later is not None and later.kind == "PutObject" and later.target_id:
                target_id = later.target_id  # ALFRED: the object of the PutObject that follows
        near = _near_poses(state, subgoal.location) if subgoal.location is not None else {}
        return cls(subgoal, instances(state, target_id), instances(state, subgoal.receptacle_id),
                   near, is_piece(target_id))  # fmt: skip

    def holds(self, state: State, last_action: int) -> bool:
        """Whether ALFRED counts the subgoal done after ``last_action`` led to ``state``."""
        kind = self.subgoal.kind
        if last_action not in VALID_ACTIONS[kind]:
            return False
        if kind == "GotoLocation":
            assert self.subgoal.location is not None
            moves = self.near.get((state.cell, state.rotation))
            if moves is None:
                return False
            looks = abs(state.horizon - self.subgoal.location[3]) // HORIZON_STEP
            return moves + looks < MIN_REACH_DISTANCE
        targets = self.targets
        if kind == "PickupObject":
            return state.held >= 0 and bool(np.any(targets == state.held))
        if kind == "PutObject":
            placed = targets[np.isin(state.parent[targets], self.receptacles)]
            # of the pieces, one the agent carried (the plan's piece is the one its expert
            # carried): the pieces cut on a table lie there before anything is put
            return bool(np.any(state.moved[placed])) if self.pieces else placed.size > 0
        if kind == "SliceObject":
            return any(not state.active[t] and int(t) in state.pieces for t in targets)
        if kind == "ToggleObject":
            return bool(np.any(state.flags[targets, ON]))
        marked = targets[state.flags[targets, _MARK[kind]] == 1]
        if kind == "CoolObject":
            return last_action == PICKUP and state.held >= 0 and bool(np.any(marked == state.held))
        return marked.size > 0


class SubgoalProgress:
    """ALFRED's index into the expert plan: how many subgoals have been completed, in order."""

    def __init__(self, state: State, plan: Sequence[Subgoal], first: int = 0,
                 last: int | None = None) -> None:  # fmt: skip
        """Track ``plan[first..last]`` (inclusive; all of it by default) from ``state``."""
        self.plan = tuple(plan)
        self.first = first
        self.last = len(self.plan) - 1 if last is None else last
        self.armed = [ArmedSubgoal.of(state, s, self.plan) for s in self.plan]
        self.index = first
        self.pose_free = first

    @property
    def completed(self) -> int:
        """Subgoals of the whole plan completed so far (the ones before ``first`` included)."""
        return self.index

    @property
    def done(self) -> bool:
        """Whether every tracked subgoal is completed."""
        return self.index > self.last

    @property
    def current(self) -> Subgoal | None:
        """The subgoal checked next (None when done)."""
        return None if self.done else self.plan[self.index]

    def update(self, state: State, last_action: int) -> bool:
        """Check the current subgoal after a step (both indices); True when ALFRED's index
        moved."""
        self._update_pose_free(state, last_action)
        if self.done or not self.armed[self.index].holds(state, last_action):
            return False
        self.index += 1
        return True

    def _update_pose_free(self, state: State, last_action: int) -> None:
        k = self.pose_free
        if k > self.last:
            return
        if self.armed[k].holds(state, last_action):
            self.pose_free = k + 1
        elif (
            self.plan[k].kind == "GotoLocation"
            and k < self.last
            and self.plan[k + 1].kind != "GotoLocation"
            and self.armed[k + 1].holds(state, last_action)
        ):
            self.pose_free = k + 2
