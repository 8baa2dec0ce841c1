"""Static reconstruction of one ALFRED floor plan, built once from every trial of it and cached.

What does not change between the trials of a floor plan:

- reachable cells: the cells of ``layouts/FloorPlanN-layout.npy`` plus every cell that an expert
  trajectory of that floor plan visits (in any split with a plan), with their 4-neighbourhood;
- static objects (furniture, appliances, lamps, faucets): ALFRED does not list them, but their
  objectIds hold their position; they are collected from every objectId of every trajectory of
  the floor plan, from ``FloorPlanN-openable.json`` (receptacle id -> interaction pose) and from
  the ``coordinateReceptacleObjectId`` of pickups;
- content points: the initial positions of objects that some expert picked up, with the
  static receptacle it took them from (``coordinateReceptacleObjectId``); they place the
  untouched objects of other trials in their receptacles (see ``containment``);
- interaction poses: the (cell, rotation) poses from which the expert interacted with each
  static object, plus the poses of ``openable.json``; a static object counts as in reach from
  such a pose even when its pivot (the objectId position, which can sit far from the visible
  surface of a long counter) is outside the geometric reach rule;
- aims: for each pose (cell, rotation, horizon), the objectIds that an expert of this floor plan
  interacted with from it, and whether the object had been picked up before. With a class-only
  interface the simulator cannot know which of two cabinets in reach the agent points at; at a
  pose where an expert acted on one of them it picks that one (the object that pose looks at;
  the most often aimed one first), elsewhere the one nearest the view centre.

:class:`SceneLibrary` finds the trials of a floor plan by folder name, reads them, builds the
scene on first use and keeps it; scenes are read-only, so any number of environments share one
library. Movable objects differ per trial and live in :mod:`slhsp.envs.alfred.world`.
"""

from __future__ import annotations

import json
from collections import Counter, OrderedDict
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slhsp.envs.alfred.geometry import FACING, rotation_index, to_grid
from slhsp.envs.alfred.objects import CLASS_ID, MOVABLE, object_class
from slhsp.envs.alfred.paths import (
    PLAN_SPLITS,
    AlfredDataError,
    TrialRef,
    layout_path,
    list_trials,
    resolve_root,
)
from slhsp.envs.alfred.trial import Trial, TrialError, parse_object_position, read_trial

MATCH_TOLERANCE = 0.011
"""Two positions within this many metres (per axis) name the same object (ids have 2 decimals)."""
BASINS = frozenset({"SinkBasin", "BathtubBasin"})
BASIN_MATCH = 1.0


@dataclass
class Scene:
    """The static part of one floor plan (read-only once built)."""

    floor_plan: str
    agent_y: float
    cells: np.ndarray  # [C, 2] int grid (gx, gz)
    neighbors: np.ndarray  # [C, 4] int: cell reached by MoveAhead facing r, -1 when blocked
    layout_cells: int  # the first layout_cells cells come from layout.npy
    static_ids: tuple[str, ...]
    static_classes: np.ndarray  # [S] int16 class ids
    static_positions: np.ndarray  # [S, 3] metres
    interaction_poses: frozenset[tuple[int, int, int]]  # (static index, cell, rotation)
    aims: dict[tuple[int, int, int], tuple[tuple[str, bool], ...]]
    """(cell, rotation, horizon) -> (objectId, whether it had been picked up before), most
    frequent first."""
    free_ahead: np.ndarray  # [C, 4] int: MoveAheads possible in a row facing r (at most 8)
    side_free: np.ndarray  # [C, 4] int: 1 if the cell to the left is free + 2 if the right one is
    content_positions: np.ndarray  # [P, 3]: where the expert found objects in a receptacle
    content_receptacles: np.ndarray  # [P] int: static index of that receptacle
    cell_index: dict[tuple[int, int], int] = field(repr=False)
    static_index: dict[str, int] = field(repr=False)
    view_cache: dict = field(default_factory=dict, repr=False)
    """Per-pose static view geometry, filled by :mod:`slhsp.envs.alfred.view` (derived data)."""

    @property
    def num_cells(self) -> int:
        """Number of reachable cells."""
        return int(self.cells.shape[0])

    @property
    def num_static(self) -> int:
        """Number of static objects."""
        return len(self.static_ids)

    def cell_of(self, gx: int, gz: int) -> int:
        """Index of the cell at grid (gx, gz), -1 when it is not reachable."""
        return self.cell_index.get((gx, gz), -1)

    def nbytes(self) -> int:
        """Approximate memory held by this scene's arrays and caches (bytes)."""
        total = self.cells.nbytes + self.neighbors.nbytes + self.static_positions.nbytes
        for value in self.view_cache.values():
            total += sum(getattr(a, "nbytes", 0) for a in value)
        return total


def expert_poses(trial: Trial) -> list[tuple[int, int, int, int]]:
    """The agent pose (gx, gz, rotation, horizon) before each low action and after the last."""
    init = trial.init_pose
    gx, gz = to_grid(init.x), to_grid(init.z)
    rotation, horizon = rotation_index(init.rotation), round(init.horizon)
    poses = [(gx, gz, rotation, horizon)]
    for action in trial.low_actions:
        name = action.action
        if name == "MoveAhead":
            gx, gz = gx + FACING[rotation][0], gz + FACING[rotation][1]
        elif name == "RotateLeft":
            rotation = (rotation - 1) % 4
        elif name == "RotateRight":
            rotation = (rotation + 1) % 4
        elif name == "LookUp":
            horizon -= 15
        elif name == "LookDown":
            horizon += 15
        poses.append((gx, gz, rotation, horizon))
    return poses


def build_scene(root: Path, floor_plan: str, trials: Iterable[Trial]) -> Scene:
    """Reconstruct ``floor_plan`` from its layout files and the expert ``trials`` of it."""
    trials = [t for t in trials if t.floor_plan == floor_plan]
    layout_file = layout_path(root, floor_plan, "layout.npy")
    try:
        layout = np.load(layout_file)
    except (OSError, ValueError) as error:
        raise AlfredDataError(f"{layout_file}: cannot read the floor layout: {error}") from error
    if layout.ndim != 2 or layout.shape[1] != 2:
        raise AlfredDataError(f"{layout_file}: expected an N x 2 array, found {layout.shape}")
    cells: dict[tuple[int, int], int] = {}
    for x, z in layout:
        cells.setdefault((to_grid(float(x)), to_grid(float(z))), len(cells))
    layout_cells = len(cells)
    trial_poses = []
    for trial in trials:
        poses = expert_poses(trial)
        trial_poses.append(poses)
        for gx, gz, _, _ in poses:
            cells.setdefault((gx, gz), len(cells))
    grid = np.array(list(cells), dtype=np.int64).reshape(-1, 2)
    neighbors = np.full((len(grid), 4), -1, dtype=np.int64)
    for index, (gx, gz) in enumerate(cells):
        for rotation, (dx, dz) in enumerate(FACING):
            neighbors[index, rotation] = cells.get((gx + dx, gz + dz), -1)

    statics = _StaticCollector()
    openable_file = layout_path(root, floor_plan, "openable.json")
    openable = _read_openable(openable_file)
    for object_id in openable:
        statics.add_id(object_id)
    for trial in trials:
        for action in trial.low_actions:
            for object_id in (action.object_id, action.receptacle_id):
                statics.add_id(object_id)
        for subgoal in trial.subgoals:
            statics.add_id(subgoal.target_id)
            statics.add_id(subgoal.receptacle_id)
            if subgoal.source is not None and subgoal.source[0] not in MOVABLE:
                statics.add_position(*subgoal.source)
    static_index = {object_id: i for i, object_id in enumerate(statics.ids)}
    static_positions = np.array(statics.positions, dtype=np.float64).reshape(-1, 3)
    static_classes = np.array([CLASS_ID[c] for c in statics.classes], dtype=np.int16)

    content_positions, content_receptacles = [], []
    for trial in trials:
        for subgoal in trial.subgoals:
            if subgoal.source is None or subgoal.target_id is None or subgoal.source[0] in MOVABLE:
                continue
            receptacle = nearest_static(static_classes, static_positions, *subgoal.source)
            if receptacle >= 0 and object_class(subgoal.target_id) == subgoal.target:
                content_positions.append(parse_object_position(subgoal.target_id))
                content_receptacles.append(receptacle)

    interaction: set[tuple[int, int, int]] = set()
    aims: dict[tuple[int, int, int], Counter[tuple[str, bool]]] = {}
    for object_id, (x, z, yaw, horizon) in openable.items():
        cell = cells.get((to_grid(x), to_grid(z)))
        if cell is not None:
            interaction.add((static_index[object_id], cell, rotation_index(yaw)))
            aims.setdefault((cell, rotation_index(yaw), int(horizon)), Counter())[
                object_id, False
            ] += 1
    for trial, poses in zip(trials, trial_poses, strict=True):
        picked: set[str] = set()
        for action, (gx, gz, rotation, horizon) in zip(trial.low_actions, poses, strict=False):
            target = action.target_id
            if target is None:
                continue
            pose = (cells[(gx, gz)], rotation, horizon)
            aims.setdefault(pose, Counter())[target, target in picked] += 1
            if action.action == "PickupObject":
                picked.add(target)
            if target in static_index:
                interaction.add((static_index[target], cells[(gx, gz)], rotation))

    agent_y = trials[0].init_pose.y if trials else 0.9
    return Scene(
        floor_plan=floor_plan,
        agent_y=float(agent_y),
        cells=grid,
        neighbors=neighbors,
        layout_cells=layout_cells,
        static_ids=tuple(statics.ids),
        static_classes=static_classes,
        static_positions=static_positions,
        interaction_poses=frozenset(interaction),
        aims={pose: tuple(i for i, _ in ids.most_common()) for pose, ids in aims.items()},
        free_ahead=_free_ahead(neighbors),
        side_free=_side_free(neighbors),
        content_positions=np.array(content_positions, dtype=np.float64).reshape(-1, 3),
        content_receptacles=np.array(content_receptacles, dtype=np.int64),
        cell_index=cells,
        static_index=static_index,
    )


def nearest_static(
    classes: np.ndarray, positions: np.ndarray, cls: str, position: tuple[float, float, float]
) -> int:
    """Index of the static object of class ``cls`` nearest to ``position``, -1 if none."""
    candidates = np.flatnonzero(classes == CLASS_ID[cls])
    if candidates.size == 0:
        return -1
    distance = np.abs(positions[candidates] - np.asarray(position)).max(axis=1)
    return int(candidates[int(distance.argmin())])


def _free_ahead(neighbors: np.ndarray, limit: int = 8) -> np.ndarray:
    free = np.zeros_like(neighbors)
    for cell in range(neighbors.shape[0]):
        for rotation in range(4):
            count, current = 0, cell
            while count < limit and neighbors[current, rotation] >= 0:
                current = neighbors[current, rotation]
                count += 1
            free[cell, rotation] = count
    return free


def _side_free(neighbors: np.ndarray) -> np.ndarray:
    free = neighbors >= 0
    left = np.roll(free, 1, axis=1)  # facing r, the left cell is the one ahead facing r - 1
    right = np.roll(free, -1, axis=1)
    return left.astype(np.int64) + 2 * right.astype(np.int64)


class _StaticCollector:
    """Collects static objects by id, merging ids and bare positions that name one object."""

    def __init__(self) -> None:
        self.ids: list[str] = []
        self.classes: list[str] = []
        self.positions: list[tuple[float, float, float]] = []
        self._known: set[str] = set()

    def add_id(self, object_id: str | None) -> None:
        if object_id is None or object_id in self._known:
            return
        cls = object_class(object_id)
        if cls in MOVABLE:
            return
        self._known.add(object_id)
        self.ids.append(object_id)
        self.classes.append(cls)
        self.positions.append(parse_object_position(object_id))

    def add_position(self, cls: str, position: tuple[float, float, float]) -> None:
        """Add the object of class ``cls`` at ``position`` unless it is known. Basin ids carry
        the numbers of their sink (``Sink|x|y|z|SinkBasin``) while coordinates give the
        basin's own position, so a basin matches the nearest known basin within 1 m."""
        tolerance = BASIN_MATCH if cls in BASINS else MATCH_TOLERANCE
        for known_cls, known in zip(self.classes, self.positions, strict=True):
            if known_cls == cls and all(
                abs(a - b) <= tolerance for a, b in zip(known, position, strict=True)
            ):
                return
        x, y, z = position
        self.add_id(f"{cls}|{x:+06.2f}|{y:+06.2f}|{z:+06.2f}")


def _read_openable(path: Path) -> dict[str, tuple[float, float, float, float]]:
    if not path.is_file():
        return {}
    try:
        raw = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as error:
        raise AlfredDataError(f"{path}: not valid JSON: {error}") from error
    if not isinstance(raw, dict):
        raise AlfredDataError(f"{path}: expected an object of objectId -> [x, z, yaw, horizon]")
    poses = {}
    for object_id, pose in raw.items():
        if object_class(object_id) not in CLASS_ID:
            raise AlfredDataError(f"{path}: {object_id}: unknown object type")
        if not (isinstance(pose, list) and len(pose) == 4):
            raise AlfredDataError(f"{path}: {object_id}: expected [x, z, yaw, horizon]")
        poses[object_id] = tuple(float(v) for v in pose)
    return poses  # type: ignore[return-value]


class SceneLibrary:
    """Reads ALFRED trials and builds floor-plan scenes on first use, keeping them for reuse.

    One library serves any number of environments in a process (scenes are read-only). Trials
    are re-read from disk on request (under a millisecond each); the last ``trial_cache``
    parsed trials are kept.
    """

    def __init__(self, alfred_root: str | Path | None = None, trial_cache: int = 256) -> None:
        self.root = resolve_root(alfred_root)
        self._refs: dict[str, list[TrialRef]] = {}
        self._by_scene: dict[int, list[TrialRef]] | None = None
        self._scenes: dict[str, Scene] = {}
        self._trials: OrderedDict[TrialRef, Trial] = OrderedDict()
        self._trial_cache = trial_cache
        self.state_cache: OrderedDict[TrialRef, Any] = OrderedDict()
        """Initial task states by trial, filled and bounded by the environments that share
        this library (see :mod:`slhsp.envs.alfred.env`)."""

    def refs(self, split: str) -> list[TrialRef]:
        """Every trial of ``split`` (listed once, by folder)."""
        if split not in self._refs:
            self._refs[split] = list_trials(self.root, split)
        return self._refs[split]

    def trial(self, ref: TrialRef) -> Trial:
        """The parsed trial ``ref`` (TrialError on bad input)."""
        cached = self._trials.get(ref)
        if cached is not None:
            self._trials.move_to_end(ref)
            return cached
        trial = read_trial(ref.path(self.root), ref)
        self._trials[ref] = trial
        while len(self._trials) > self._trial_cache:
            self._trials.popitem(last=False)
        return trial

    def find(self, split: str, key: str) -> TrialRef:
        """The trial of ``split`` named ``key``: ``task/trial``, the trial folder, or the
        ``split/task/trial`` key."""
        key = key.strip("/")
        for ref in self.refs(split):
            if key in (ref.trial, ref.key, f"{ref.task}/{ref.trial}"):
                return ref
        raise AlfredDataError(f"no trial {key!r} in split {split}")

    def floor_plan_refs(self, floor_plan: str) -> list[TrialRef]:
        """The trials of ``floor_plan`` in every split with a plan (found by folder name)."""
        if self._by_scene is None:
            self._by_scene = {}
            for split in PLAN_SPLITS:
                for ref in self.refs(split):
                    self._by_scene.setdefault(ref.scene_number or -1, []).append(ref)
        number = floor_plan.removeprefix("FloorPlan")
        return list(self._by_scene.get(int(number), [])) if number.isdigit() else []

    def scene(self, floor_plan: str, skip_bad: bool = True) -> Scene:
        """The scene of ``floor_plan``, built on first use from all its trials.

        With ``skip_bad`` a trial that fails to read is left out of the reconstruction (its
        own replay reports the error); otherwise the TrialError propagates.
        """
        scene = self._scenes.get(floor_plan)
        if scene is None:
            trials = []
            for ref in self.floor_plan_refs(floor_plan):
                try:
                    trials.append(read_trial(ref.path(self.root), ref))
                except TrialError:
                    if not skip_bad:
                        raise
            scene = build_scene(self.root, floor_plan, trials)
            self._scenes[floor_plan] = scene
        return scene

    def loaded_scenes(self) -> list[Scene]:
        """The scenes built so far."""
        return list(self._scenes.values())
