"""Infer where each movable object starts: in or on which receptacle (ALFRED does not record it).

Rules, first match wins:

1. the trial's own plan: a PickupObject subgoal that first touches the object names the
   receptacle it is taken from (``coordinateReceptacleObjectId``: class and position);
2. the trial's own actions: an object first picked up right after the expert opened a
   receptacle (in the same subgoal, not closed in between) starts in that receptacle;
3. sitting in a movable receptacle: an object that is not itself a receptacle and lies within
   the receptacle class's extent (``MOVABLE_EXTENT``: horizontal radius and height range around
   its position, measured on the expert data) starts in the nearest such receptacle;
4. the floor plan's content points (see :mod:`slhsp.envs.alfred.scene`): the receptacle in which
   some expert found an object within 0.5 m of this one's position (leave-one-trial-out
   agreement with rule 1 on the expert data: 95 %);
5. otherwise it stands free (no receptacle).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from slhsp.envs.alfred.objects import MOVABLE_RECEPTACLES, RECEPTACLES
from slhsp.envs.alfred.scene import Scene
from slhsp.envs.alfred.trial import Trial

MOVABLE_EXTENT: dict[str, tuple[float, float, float]] = {
    "Bowl": (0.15, -0.03, 0.2),
    "Box": (0.4, -0.35, 0.1),
    "Cup": (0.15, -0.03, 0.25),
    "Mug": (0.15, -0.03, 0.25),
    "Pan": (0.25, -0.03, 0.2),
    "Plate": (0.17, -0.03, 0.1),
    "Pot": (0.2, -0.05, 0.3),
}
"""Movable receptacle class -> (horizontal radius, lowest and highest height offset) in metres
of what lies in it (the Box position is its top: its contents sit below it)."""
LONG_OBJECTS = frozenset(
    {"ButterKnife", "Fork", "Knife", "Ladle", "Pen", "Pencil", "Spatula", "Spoon"}
)
LONG_EXTRA = 0.1
"""Long objects have their position at one end: their extent test is 0.1 m more generous."""
CONTENT_POINT_RADIUS = 0.5


def infer_parents(
    scene: Scene,
    trial: Trial,
    ids: Sequence[str],
    classes: Sequence[str],
    positions: np.ndarray,
) -> list[int]:
    """The initial receptacle (object index, -1 for none) of every object ``ids[i]``.

    The first ``scene.num_static`` objects are the scene's static objects, in scene order.
    """
    count = len(ids)
    parents = [-1] * count
    index = {object_id: i for i, object_id in enumerate(ids)}
    first_touch = _first_touches(trial)
    spans = trial.subgoal_spans()
    movable_receptacles = [
        i for i in range(scene.num_static, count) if classes[i] in MOVABLE_RECEPTACLES
    ]

    def resolve(cls: str, position: tuple[float, float, float]) -> int:
        candidates = [i for i in range(count) if classes[i] == cls]
        if not candidates:
            return -1
        distance = np.abs(positions[candidates] - np.asarray(position)).max(axis=1)
        return candidates[int(distance.argmin())]

    # rule 1: the receptacle named by the pickup that first touches the object
    for subgoal, (first, last) in zip(trial.subgoals, spans, strict=True):
        if subgoal.kind != "PickupObject" or subgoal.source is None:
            continue
        target = index.get(subgoal.target_id or "")
        if target is None or not first <= first_touch.get(subgoal.target_id or "", -1) <= last:
            continue
        receptacle = resolve(*subgoal.source)
        if receptacle >= 0 and receptacle != target:
            parents[target] = receptacle

    # rule 2: picked up from a receptacle the expert had just opened
    opened: dict[int, int] = {}
    for t, action in enumerate(trial.low_actions):
        opened = {k: v for k, v in opened.items() if v == action.subgoal}
        target = index.get(action.object_id or "")
        if target is None:
            continue
        if action.action == "OpenObject":
            opened[target] = action.subgoal
        elif action.action == "CloseObject":
            opened.pop(target, None)
        elif (
            action.action == "PickupObject"
            and first_touch.get(action.object_id or "") == t
            and parents[target] < 0
            and opened
        ):
            parents[target] = next(reversed(opened))

    unknown = [i for i in range(scene.num_static, count) if parents[i] < 0]
    if unknown:
        found = _in_movable_receptacles(unknown, classes, positions, movable_receptacles)
        rest = [i for i, r in zip(unknown, found, strict=True) if r < 0]
        for i, r in zip(unknown, found, strict=True):
            parents[i] = r
        for i, r in zip(rest, _nearest_content_points(scene, positions[rest]), strict=True):
            parents[i] = r
    return parents


def _first_touches(trial: Trial) -> dict[str, int]:
    """objectId -> index of the first low action that acts on it."""
    first: dict[str, int] = {}
    for t, action in enumerate(trial.low_actions):
        for object_id in (action.object_id, action.receptacle_id):
            if object_id is not None and object_id not in first:
                first[object_id] = t
    return first


def _in_movable_receptacles(
    objects: list[int], classes: Sequence[str], positions: np.ndarray, receptacles: list[int]
) -> list[int]:
    """Rule 3 for many objects at once: the nearest movable receptacle whose extent holds each
    object (-1 for none)."""
    if not receptacles:
        return [-1] * len(objects)
    extent = np.array([MOVABLE_EXTENT.get(classes[r], (0.12, 0.0, 0.25)) for r in receptacles])
    extra = np.array([LONG_EXTRA if classes[i] in LONG_OBJECTS else 0.0 for i in objects])
    offset = positions[objects][:, None, :] - positions[receptacles][None, :, :]  # [O, R, 3]
    horizontal = np.hypot(offset[..., 0], offset[..., 2])
    inside = (
        (horizontal <= extent[None, :, 0] + extra[:, None])
        & (offset[..., 1] >= extent[None, :, 1])
        & (offset[..., 1] <= extent[None, :, 2])
        & (np.array(objects)[:, None] != np.array(receptacles)[None, :])
    )
    inside &= np.array([classes[i] not in RECEPTACLES for i in objects])[:, None]
    horizontal = np.where(inside, horizontal, np.inf)
    best = horizontal.argmin(axis=1)
    return [receptacles[int(b)] if inside[k, b] else -1 for k, b in enumerate(best)]


def _nearest_content_points(scene: Scene, positions: np.ndarray) -> list[int]:
    """Rule 4 for many positions: the receptacle of the nearest content point within 0.5 m."""
    if scene.content_positions.shape[0] == 0 or positions.shape[0] == 0:
        return [-1] * positions.shape[0]
    distance = np.linalg.norm(positions[:, None, :] - scene.content_positions[None], axis=2)
    best = distance.argmin(axis=1)
    close = distance[np.arange(len(best)), best] <= CONTENT_POINT_RADIUS
    return [
        int(scene.content_receptacles[b]) if ok else -1 for b, ok in zip(best, close, strict=True)
    ]
