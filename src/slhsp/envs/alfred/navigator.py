"""Shortest navigation to a pose from which an object of a given class is in reach.

Breadth-first search over agent poses (cell, rotation, horizon) with the five navigation actions.
A pose is a goal when an instance of the class is in reach there by the rules of
:mod:`slhsp.envs.alfred.view` (an object inside a closed container counts by its outermost
container, which is what the agent must go to). Used by the "+nav" agents (a rule-based
navigator with ground-truth information, as in the paper) and by checks.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from slhsp.envs.alfred.actions import LOOK_DOWN, LOOK_UP, MOVE_AHEAD, ROTATE_LEFT, ROTATE_RIGHT
from slhsp.envs.alfred.geometry import GRID, HORIZON_MAX, HORIZON_MIN, HORIZON_STEP, relative_from
from slhsp.envs.alfred.objects import IS_MOVABLE, IS_OPENABLE
from slhsp.envs.alfred.state import OPEN, State
from slhsp.envs.alfred.view import (
    MOVABLE_REACH,
    MOVABLE_REACH_ANGLE,
    MOVABLE_REACH_PITCH,
    STATIC_REACH,
    STATIC_REACH_ANGLE,
)

HORIZONS = tuple(range(HORIZON_MIN, HORIZON_MAX + 1, HORIZON_STEP))


def goal_poses(state: State, class_ids: set[int]) -> np.ndarray:
    """[cells, 4, horizons] bool: poses from which an instance of ``class_ids`` is in reach."""
    scene = state.scene
    cells = scene.cells.astype(np.float64) * GRID
    goal = np.zeros((scene.num_cells, 4, len(HORIZONS)), dtype=bool)
    hidden, carried = state.masks()
    targets = [
        i
        for i in range(state.num_objects)
        if state.active[i] and int(state.classes[i]) in class_ids and not carried[i]
    ]
    statics, movables = set(), set()
    for index in targets:
        if hidden[index]:
            index = _outermost_closed(state, index)
        (movables if IS_MOVABLE[state.classes[index]] else statics).add(index)
    camera_y = state.camera_y
    for index in statics:
        position = state.positions[index]
        for rotation in range(4):
            distance, angle, _ = relative_from(cells, rotation, camera_y, position)
            ok = (distance <= STATIC_REACH) & (np.abs(angle) <= STATIC_REACH_ANGLE)
            goal[ok, rotation, :] = True
    for static, cell, rotation in scene.interaction_poses:
        if static in statics:
            goal[cell, rotation, :] = True
    for index in movables:
        position = state.positions[index]
        for rotation in range(4):
            distance, angle, down = relative_from(cells, rotation, camera_y, position)
            near = (distance <= MOVABLE_REACH) & (np.abs(angle) <= MOVABLE_REACH_ANGLE)
            for h, horizon in enumerate(HORIZONS):
                goal[:, rotation, h] |= near & (np.abs(down - horizon) <= MOVABLE_REACH_PITCH)
    ids = {state.ids[i] for i in movables}
    if ids:
        for (cell, rotation, horizon), aimed in scene.aims.items():
            if horizon in HORIZONS and ids.intersection(i for i, _ in aimed):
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
    goal = goal_poses(state, class_ids)
    if not goal.any():
        return None
    neighbors = state.scene.neighbors
    start = (state.cell, state.rotation, HORIZONS.index(state.horizon))
    previous: dict[tuple[int, int, int], tuple[tuple[int, int, int], int] | None] = {start: None}
    queue = deque([start])
    last_h = len(HORIZONS) - 1
    while queue:
        pose = queue.popleft()
        cell, rotation, h = pose
        if goal[cell, rotation, h]:
            actions = []
            while previous[pose] is not None:
                pose, action = previous[pose]  # type: ignore[misc]
                actions.append(action)
            return actions[::-1]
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
