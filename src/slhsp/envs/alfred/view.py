"""The agent's egocentric, partial view: which objects it sees and which it can reach.

Visibility (what appears in the observation):

- a movable object is seen when it lies in the 60-degree view (|horizontal angle| <= 30 and
  |vertical angle from the camera axis| <= 30) within 3 m, and is not inside a closed container
  or carried; a static object (furniture, appliances) is seen within 6 m in the horizontal view;
- any object in reach is seen too.

Reach (what an interaction can act on); with it 99.99 % of the expert's train actions succeed
(the few failures are two containers aimed at from one pose, see ``Scene.aims``):

- movable: within 1.5 m, |horizontal angle| <= 45 and |vertical angle from the camera axis|
  <= 35 (so looking up or down matters); from a pose at which an expert of this floor plan
  acted on this very object (``Scene.aims``; the aim holds while the object has been moved as
  much as when the expert aimed: not yet, or already picked up once), within 2 m, 60 and 45
  degrees; the aims of the trial's own expert come first, then those of the floor plan's;
- static: within 2.0 m and |horizontal angle| <= 80 (static positions are pivots that can lie
  far from the visible surface, so no vertical limit), or from a pose at which an expert of
  this floor plan interacted with it (``Scene.interaction_poses``).

The observation is a uint8 array [32, 14]. Row 0 is the agent, rows 1..31 the seen objects
(those in reach first, then the nearest; the kept rows sorted by distance); unused rows are 0.

=====  ==============================  ===================================================
col    object rows                     agent row (row 0)
=====  ==============================  ===================================================
0      class id + 1 (0 = empty row)    held object's class id + 1 (0 = hands empty)
1      distance bin (0.25 m, 0..23)    camera pitch bin: (horizon + 30) / 15, 0..6
2      horizontal angle bin (10 deg,   free cells straight ahead, 0..8
       0..18, 9 = straight ahead,
       higher = to the right; beyond
       +-90 in the edge bins)
3      vertical bin from camera axis   1 if the cell to the left is free + 2 if the one to
       (10 deg, 0..12, 6 = centre,     the right is free
       higher = below)
4-11   open, on, hot, cold, clean,     the same flags of the held object
       dirty, filled, nonempty
12     class id + 1 of its receptacle  class id + 1 of something inside the held object
13     1 if in reach                   1 if the last action failed
=====  ==============================  ===================================================
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slhsp.envs.alfred.geometry import CAMERA_HEIGHT, GRID, HORIZON_MIN, HORIZON_STEP, relative
from slhsp.envs.alfred.objects import CLASSES, IS_MOVABLE, IS_OPENABLE, NUM_CLASSES, human_name
from slhsp.envs.alfred.scene import Scene
from slhsp.envs.alfred.state import FLAG_NAMES, OPEN, State

ROWS, FEATURES = 32, 14
MOVABLE_REACH, MOVABLE_REACH_ANGLE, MOVABLE_REACH_PITCH = 1.5, 45.0, 35.0
STATIC_REACH, STATIC_REACH_ANGLE = 2.0, 80.0
AIMED_REACH, AIMED_REACH_ANGLE, AIMED_REACH_PITCH = 2.0, 60.0, 45.0
VIEW_HALF_ANGLE, MOVABLE_VIEW_RANGE, STATIC_VIEW_RANGE = 30.0, 3.0, 6.0
DISTANCE_BINS, ANGLE_BINS, PITCH_BINS = 24, 19, 13
VOCAB_SIZES: tuple[int, ...] = (
    NUM_CLASSES + 1,
    DISTANCE_BINS,
    ANGLE_BINS,
    PITCH_BINS,
    *([2] * len(FLAG_NAMES)),
    NUM_CLASSES + 1,
    2,
)
"""Number of values of each observation column (the maximum over agent and object rows)."""


@dataclass(frozen=True)
class View:
    """One view: the observation and the objects behind its rows and in reach."""

    observation: np.ndarray  # [ROWS, FEATURES] uint8 (column 13 of row 0 set by the caller)
    objects: np.ndarray  # [R] object indices of rows 1..R
    distance: np.ndarray  # [R] metres
    angle: np.ndarray  # [R] degrees, + right
    reach: np.ndarray  # [K] indices of every object in reach, in the order interactions try them
    reach_distance: np.ndarray  # [K] metres


def _static_geometry(scene: Scene, cell: int, rotation: int) -> tuple[np.ndarray, ...]:
    """(index, distance, angle, down, reach, seen) of the static objects seen or reachable from
    (cell, rotation), horizon-independent; cached on the scene."""
    key = (cell, rotation)
    cached = scene.view_cache.get(key)
    if cached is not None:
        return cached
    gx, gz = scene.cells[cell]
    distance, angle, down = relative(
        float(gx) * GRID,
        float(gz) * GRID,
        rotation,
        scene.agent_y + CAMERA_HEIGHT,
        scene.static_positions,
    )
    reach = (distance <= STATIC_REACH) & (np.abs(angle) <= STATIC_REACH_ANGLE)
    for index in range(scene.num_static):
        if not reach[index] and (index, cell, rotation) in scene.interaction_poses:
            reach[index] = True
    seen = reach | ((np.abs(angle) <= VIEW_HALF_ANGLE) & (distance <= STATIC_VIEW_RANGE))
    keep = np.flatnonzero(seen)
    cached = (keep, distance[keep], angle[keep], down[keep], reach[keep])
    scene.view_cache[key] = cached
    return cached


_RAD = 180.0 / np.pi
_HALF_ANGLE_BIN, _HALF_PITCH_BIN = ANGLE_BINS // 2, PITCH_BINS // 2


def _movable_geometry(
    state: State, candidates: np.ndarray, cell: int, rotation: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance, angle and down angle of the candidate movables (axis-aligned facing makes the
    projections sign flips)."""
    positions = state.positions[candidates]
    gx, gz = state.scene.cells[cell]
    dx = positions[:, 0] - gx * GRID
    dz = positions[:, 2] - gz * GRID
    if rotation == 0:
        forward, right = dz, dx
    elif rotation == 1:
        forward, right = dx, -dz
    elif rotation == 2:
        forward, right = -dz, -dx
    else:
        forward, right = -dx, dz
    distance = np.hypot(dx, dz)
    angle = np.arctan2(right, forward) * _RAD
    down = np.arctan2(state.camera_y - positions[:, 1], distance) * _RAD
    return distance, angle, down


def compute_view(state: State) -> View:
    """The view of the agent in ``state``."""
    scene = state.scene
    cell, rotation, horizon = state.cell, state.rotation, state.horizon
    s_index, s_distance, s_angle, s_down, s_reach = _static_geometry(scene, cell, rotation)
    candidates = state.visible_candidates()
    m_distance, m_angle, m_down = _movable_geometry(state, candidates, cell, rotation)
    m_pitch = np.abs(m_down - horizon)
    m_abs_angle = np.abs(m_angle)
    near = m_distance <= MOVABLE_REACH
    m_reach = near & (m_abs_angle <= MOVABLE_REACH_ANGLE) & (m_pitch <= MOVABLE_REACH_PITCH)
    aimed_objects: list[int] = []
    pose = (cell, rotation, horizon)
    aimed_ids = state.trial_aims.get(pose, ()) + scene.aims.get(pose, ())
    if aimed_ids:
        # an aim holds while the object is as moved (or not) as when the expert aimed at it
        for object_id, was_moved in aimed_ids:
            index = state.index_of.get(object_id, -1)
            if index >= 0 and state.moved[index] == was_moved and index not in aimed_objects:
                aimed_objects.append(index)
        aimed_mask = np.zeros(state.num_objects, dtype=bool)
        aimed_mask[aimed_objects] = True
        m_reach |= (
            aimed_mask[candidates]
            & (m_distance <= AIMED_REACH)
            & (m_abs_angle <= AIMED_REACH_ANGLE)
            & (m_pitch <= AIMED_REACH_PITCH)
        )
    m_seen = m_reach | (
        (m_abs_angle <= VIEW_HALF_ANGLE)
        & (m_distance <= MOVABLE_VIEW_RANGE)
        & (m_pitch <= VIEW_HALF_ANGLE)
    )
    seen = m_seen.nonzero()[0]
    index = np.concatenate((s_index, candidates[seen]))
    distance = np.concatenate((s_distance, m_distance[seen]))
    angle = np.concatenate((s_angle, m_angle[seen]))
    pitch = np.concatenate((s_down, m_down[seen]))
    pitch -= horizon
    reach = np.concatenate((s_reach, m_reach[seen]))

    reach_order = reach.nonzero()[0]
    if reach_order.size > 1:
        # interactions try the aimed object first, then the one nearest the view centre
        priority = np.hypot(angle[reach_order], pitch[reach_order])
        for rank, aimed in enumerate(aimed_objects):
            priority[index[reach_order] == aimed] -= 1000.0 - rank
        reach_order = reach_order[np.argsort(priority, kind="stable")]
    if index.size > ROWS - 1:
        keep = np.lexsort((distance, ~reach))[: ROWS - 1]
        keep = keep[np.argsort(distance[keep], kind="stable")]
    else:
        keep = np.argsort(distance, kind="stable")
    rows = index[keep]
    row_distance = distance[keep]
    row_angle = angle[keep]

    observation = np.zeros((ROWS, FEATURES), dtype=np.uint8)
    body = observation[1 : rows.size + 1]
    classes = state.classes
    body[:, 0] = classes[rows] + 1
    body[:, 1] = np.minimum(row_distance * (1.0 / GRID), DISTANCE_BINS - 1)
    # objects in reach from an expert's interaction pose can lie beyond +-90 degrees: clip
    angle_bin = np.clip(np.rint(row_angle * 0.1), -_HALF_ANGLE_BIN, _HALF_ANGLE_BIN)
    body[:, 2] = angle_bin + _HALF_ANGLE_BIN
    pitch_bin = np.rint(pitch[keep] * 0.1)
    np.minimum(pitch_bin, _HALF_PITCH_BIN, out=pitch_bin)
    np.maximum(pitch_bin, -_HALF_PITCH_BIN, out=pitch_bin)
    body[:, 3] = pitch_bin + _HALF_PITCH_BIN
    body[:, 4:12] = state.flags[rows]
    parents = state.parent[rows]
    body[:, 12] = state.parent_class1[parents]
    body[:, 13] = reach[keep]

    agent = observation[0]
    held = state.held
    if held >= 0:
        agent[0] = classes[held] + 1
        agent[4:12] = state.flags[held]
        inside = np.flatnonzero((state.parent == held) & state.active)
        if inside.size:
            agent[12] = classes[inside[0]] + 1
    agent[1] = (horizon - HORIZON_MIN) // HORIZON_STEP
    agent[2] = scene.free_ahead[cell, rotation]
    agent[3] = scene.side_free[cell, rotation]
    return View(
        observation=observation,
        objects=rows,
        distance=row_distance,
        angle=row_angle,
        reach=index[reach_order],
        reach_distance=distance[reach_order],
    )


_INSIDE = frozenset(
    {"Box", "Cabinet", "Cup", "Drawer", "Fridge", "GarbageCan", "Microwave", "Mug", "Pot",
     "Safe", "SinkBasin", "BathtubBasin", "Bowl", "LaundryHamper", "Pan"}
)  # fmt: skip


def _article(words: str) -> str:
    return ("an " if words[:1] in "aeiou" else "a ") + words


def _object_words(state: State, index: int) -> str:
    flags = state.flags[index]
    words = [FLAG_NAMES[f] for f in (1, 2, 3, 4, 5, 6) if flags[f]]
    cls = CLASSES[int(state.classes[index])]
    if IS_OPENABLE[state.classes[index]]:
        words.insert(0, "open" if flags[OPEN] else "closed")
    return _article(" ".join([*words, human_name(cls)]))


def describe(state: State, view: View | None = None, limit: int = 12) -> str:
    """The view as a short text: "you see: a fridge ahead at 1.2 m, ...; you hold nothing"."""
    view = view or state.view()
    parts = []
    for index, distance, angle in zip(
        view.objects[:limit], view.distance[:limit], view.angle[:limit], strict=True
    ):
        text = _object_words(state, int(index))
        parent = int(state.parent[index])
        if parent >= 0 and IS_MOVABLE[state.classes[index]]:
            container = CLASSES[int(state.classes[parent])]
            preposition = "in" if container in _INSIDE else "on"
            text += f" {preposition} the {human_name(container)}"
        side = "ahead" if abs(angle) <= 10 else ("to your right" if angle > 0 else "to your left")
        parts.append(f"{text} {side} at {distance:.1f} m")
    seen = ", ".join(parts) if parts else "nothing"
    if len(view.objects) > limit:
        seen += f" and {len(view.objects) - limit} more"
    if state.held >= 0:
        holding = f"you hold {_object_words(state, state.held)}"
    else:
        holding = "you hold nothing"
    return f"you see: {seen}; {holding}"
