"""Shortest navigation in the symbolic scene: to a pose, or to where an object is in reach.

Breadth-first search over agent poses (cell, rotation, horizon) with the five navigation
actions. Goals:

- a pose (``path_to_pose``): the GotoLocation target pose of the expert plan (the ``pose``
  navigator of "+nav");
- a class (``shortest_path``): any pose from which an instance is in reach by the rules of
  :mod:`slhsp.envs.alfred.view`;
- instances (``path_to_instances``): poses from which one of the given objects is in reach
  (with one of its companions, where some pose has both); it also says which one, so that the
  interaction that follows can act on it (the ``scene`` navigator). Among those it prefers the
  poses about as close as ALFRED's expert stands (``PREFERRED_REACH``: within 0.75 m of the
  object, then 1 m, then 1.25 m of a movable / 1.5 m of a static one's centre, by geometry
  alone; the expert acts from a median 0.73 m, the edge of reach is 1.5 and 2 m), and falls
  back to any pose in reach when none of those can be reached.

An object inside a closed container needs its outermost closed container in reach, and itself
in reach once that is opened (when some pose has both).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping, Sequence

import numpy as np

from slhsp.envs.alfred.actions import LOOK_DOWN, LOOK_UP, MOVE_AHEAD, ROTATE_LEFT, ROTATE_RIGHT
from slhsp.envs.alfred.geometry import GRID, HORIZON_MAX, HORIZON_MIN, HORIZON_STEP, relative_from
from slhsp.envs.alfred.objects import IS_MOVABLE, IS_OPENABLE
from slhsp.envs.alfred.scene import Scene
from slhsp.envs.alfred.state import OPEN, State
from slhsp.envs.alfred.view import (
    MOVABLE_REACH,
    MOVABLE_REACH_ANGLE,
    MOVABLE_REACH_PITCH,
    STATIC_REACH,
    STATIC_REACH_ANGLE,
)

HORIZONS = tuple(range(HORIZON_MIN, HORIZON_MAX + 1, HORIZON_STEP))
FULL_REACH = (MOVABLE_REACH, STATIC_REACH)
PREFERRED_REACH = ((0.75, 0.75), (1.0, 1.0), (1.25, 1.5))
"""The distances (metres to a movable object, to a static one's centre) within which
``path_to_instances`` prefers to stand, closest first, before anywhere in reach."""


def goal_poses(state: State, class_ids: set[int]) -> np.ndarray:
    """[cells, 4, horizons] bool: poses from which an instance of ``class_ids`` is in reach."""
    goal = np.zeros((state.scene.num_cells, 4, len(HORIZONS)), dtype=bool)
    for index in _instances(state, class_ids):
        goal |= instance_poses(state, index)
    return goal


def _instances(state: State, class_ids: set[int]) -> list[int]:
    """Active, not carried objects of ``class_ids``."""
    _, carried = state.masks()
    return [
        i
        for i in range(state.num_objects)
        if state.active[i] and int(state.classes[i]) in class_ids and not carried[i]
    ]


def instance_poses(state: State, index: int, reach: tuple[float, float] = FULL_REACH) -> np.ndarray:
    """[cells, 4, horizons] bool: poses from which object ``index`` can be acted on (inside a
    closed container: the container in reach, and the object too where some pose has both)
    from at most ``reach`` metres (movable, static; capped by the interaction rules')."""
    hidden, _ = state.masks()
    if not hidden[index]:
        return _reach_poses(state, {index}, reach)
    container = _reach_poses(state, {_outermost_closed(state, index)}, reach)
    both = container & _reach_poses(state, {index}, reach)
    return both if both.any() else container


def _reach_poses(
    state: State, objects: set[int], reach: tuple[float, float] = FULL_REACH
) -> np.ndarray:
    """Poses from which one of ``objects`` is in reach, as if nothing hid it, from at most
    ``reach`` metres (movable, static)."""
    movable_reach, static_reach = min(reach[0], MOVABLE_REACH), min(reach[1], STATIC_REACH)
    scene = state.scene
    cells = scene.cells.astype(np.float64) * GRID
    goal = np.zeros((scene.num_cells, 4, len(HORIZONS)), dtype=bool)
    statics, movables = set(), set()
    for index in objects:
        (movables if IS_MOVABLE[state.classes[index]] else statics).add(index)
    camera_y = state.camera_y
    for index in statics:
        position = state.positions[index]
        for rotation in range(4):
            distance, angle, _ = relative_from(cells, rotation, camera_y, position)
            ok = (distance <= static_reach) & (np.abs(angle) <= STATIC_REACH_ANGLE)
            goal[ok, rotation, :] = True
    # the experts' own poses count only at full reach: a preferred reach is geometry alone
    full = reach[0] >= MOVABLE_REACH and reach[1] >= STATIC_REACH
    for static, cell, rotation in scene.interaction_poses if full else ():
        if static in statics:
            goal[cell, rotation, :] = True
    for index in movables:
        position = state.positions[index]
        for rotation in range(4):
            distance, angle, down = relative_from(cells, rotation, camera_y, position)
            near = (distance <= movable_reach) & (np.abs(angle) <= MOVABLE_REACH_ANGLE)
            for h, horizon in enumerate(HORIZONS):
                goal[:, rotation, h] |= near & (np.abs(down - horizon) <= MOVABLE_REACH_PITCH)
    # an expert's aim holds while the object is as moved as when the expert aimed (view.py)
    aims = {(state.ids[i], bool(state.moved[i])) for i in movables}
    if aims and full:
        for (cell, rotation, horizon), aimed in scene.aims.items():
            if horizon in HORIZONS and aims.intersection(aimed):
                goal[cell, rotation, HORIZONS.index(horizon)] = True
    return goal


def _outermost_closed(state: State, index: int) -> int:
    outer = index
    current = int(state.parent[index])
    while current >= 0:
        if IS_OPENABLE[state.classes[current]] and not state.flags[current, OPEN]:
            outer = current
        current = int(state.parent[current])
    return outer


def shortest_path(state: State, class_ids: set[int]) -> list[int] | None:
    """Navigation action ids from the current pose to the nearest goal pose ([] when already
    there), or None when no reachable pose has an instance of ``class_ids`` in reach."""
    if state.held >= 0 and int(state.classes[state.held]) in class_ids:
        return []
    found = _search(state, goal_poses(state, class_ids))
    return None if found is None else found[0]


def path_to_instances(
    state: State, objects: list[int], companions: Mapping[int, Sequence[int]] | None = None
) -> tuple[list[int], int, int | None] | None:
    """The shortest path to a pose from which one of ``objects`` can be acted on (and one of
    its companions too where some pose allows both: a sink basin's faucet, what the step after
    acts on), which one (the first in ``objects`` order where several can) and that companion
    (None: none in reach there); None when none can be reached."""
    if not objects:
        return None
    masks: list[np.ndarray] = []
    together: list[list[tuple[int, np.ndarray]]] = []  # (companion, poses with both) per object
    for index in objects:
        mask = instance_poses(state, index)
        others = [(c, instance_poses(state, c)) for c in (companions or {}).get(index, ())]
        both = [(c, mask & reach) for c, reach in others]
        both = [(c, m) for c, m in both if m.any()]
        if both:
            mask = np.logical_or.reduce([m for _, m in both])
        masks.append(mask)
        together.append(both)
    found = None
    for reach in PREFERRED_REACH:
        close = [m & instance_poses(state, i, reach) for m, i in zip(masks, objects, strict=True)]
        found = _search(state, np.logical_or.reduce(close))
        if found is not None:
            break
    found = found or _search(state, np.logical_or.reduce(masks))
    if found is None:
        return None
    actions, (cell, rotation, h) = found
    k = next(k for k, mask in enumerate(masks) if mask[cell, rotation, h])
    companion = next((c for c, m in together[k] if m[cell, rotation, h]), None)
    return actions, objects[k], companion


def path_to_each_class(state: State, groups: list[list[int]]) -> tuple[list[int], list[int]] | None:
    """The shortest path to a pose from which an object of every group can be acted on (one
    group per class an ambiguous instruction may mean), and the objects in reach there; None
    when no pose has them all."""
    masks = [[instance_poses(state, index) for index in group] for group in groups if group]
    if not masks:
        return None
    joint = np.logical_and.reduce([np.logical_or.reduce(group) for group in masks])
    found = _search(state, joint)
    if found is None:
        return None
    actions, (cell, rotation, h) = found
    chosen = [
        next(
            index for index, mask in zip(group, group_masks, strict=True) if mask[cell, rotation, h]
        )
        for group, group_masks in zip([g for g in groups if g], masks, strict=True)
    ]
    return actions, chosen


Pose = tuple[int, int, int]
"""(cell, rotation index, horizon index)."""


def path_back(state: State, pose: tuple[int, int, int]) -> list[int] | None:
    """The shortest path to the pose (cell, rotation index, horizon in degrees) the agent
    stood at before; None when it is not reachable."""
    cell, rotation, horizon = pose
    goal = np.zeros((state.scene.num_cells, 4, len(HORIZONS)), dtype=bool)
    goal[cell, rotation % 4, HORIZONS.index(horizon)] = True
    found = _search(state, goal)
    return None if found is None else found[0]


def path_to_pose(state: State, location: tuple[int, int, int, int]) -> list[int] | None:
    """The shortest path to the pose ``location`` (grid x, grid z, rotation, horizon degrees);
    None when that pose is not reachable."""
    gx, gz, rotation, horizon = location
    if horizon not in HORIZONS:
        return None
    return path_back(state, (location_cell(state.scene, gx, gz), rotation, horizon))


def location_cell(scene: Scene, gx: int, gz: int) -> int:
    """The cell of a plan location (grid x, z); where the rebuilt floor lacks that cell (a few
    FloorPlan418 and 321 poses), the nearest cell."""
    cell = scene.cell_of(gx, gz)
    if cell >= 0:
        return cell
    offsets = np.abs(scene.cells - np.array([gx, gz])).sum(axis=1)
    return int(offsets.argmin())


def _search(state: State, goal: np.ndarray) -> tuple[list[int], Pose] | None:
    """Breadth-first search from the agent's pose to the nearest pose where ``goal`` holds:
    the actions and that pose (cell, rotation, horizon index)."""
    if not goal.any():
        return None
    neighbors = state.scene.neighbors
    start = (state.cell, state.rotation, HORIZONS.index(state.horizon))
    previous: dict[Pose, tuple[Pose, int] | None] = {start: None}
    queue = deque([start])
    last_h = len(HORIZONS) - 1
    while queue:
        pose = queue.popleft()
        cell, rotation, h = pose
        if goal[cell, rotation, h]:
            actions, end = [], pose
            while previous[pose] is not None:
                pose, action = previous[pose]  # type: ignore[misc]
                actions.append(action)
            return actions[::-1], end
        moves = [
            ((cell, (rotation - 1) % 4, h), ROTATE_LEFT),
            ((cell, (rotation + 1) % 4, h), ROTATE_RIGHT),
        ]
        ahead = int(neighbors[cell, rotation])
        if ahead >= 0:
            moves.insert(0, ((ahead, rotation, h), MOVE_AHEAD))
        if h > 0:
            moves.append(((cell, rotation, h - 1), LOOK_UP))
        if h < last_h:
            moves.append(((cell, rotation, h + 1), LOOK_DOWN))
        for nxt, action in moves:
            if nxt not in previous:
                previous[nxt] = (pose, action)
                queue.append(nxt)
    return None
