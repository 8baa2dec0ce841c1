"""The mutable state of one ALFRED task: objects, their states and places, and the agent.

Objects are rows of small arrays: the scene's static objects first (shared ids), then the
trial's movable objects (``scene.object_poses``), then one inactive slot per piece that slicing
can create. Each object is in exactly one place: held by the agent, inside/on one receptacle
(``parent``), standing free, or gone (a sliced object, an unsliced piece). Contents go wherever
their container goes.

The initial state of a trial (:func:`initial_state`) follows the README's measured rules: all
openables closed except Laptops and Boxes (unless the expert's first action on one says
otherwise), all toggles off (``scene.object_toggles`` lamps, and any object the expert first
switches off starts on), dirty-able objects dirty in ``dirty_and_empty`` scenes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from slhsp.envs.alfred.containment import infer_parents
from slhsp.envs.alfred.geometry import (
    CAMERA_HEIGHT,
    GRID,
    HORIZON_MAX,
    HORIZON_MIN,
    rotation_index,
    to_grid,
)
from slhsp.envs.alfred.objects import (
    CLASS_ID,
    CLASSES,
    DIRTYABLE,
    IS_MOVABLE,
    IS_OPENABLE,
    MOVABLE,
    OPEN_AT_START,
    OPENABLE,
    SLICES,
    TOGGLEABLE,
    object_class,
)
from slhsp.envs.alfred.scene import MATCH_TOLERANCE, Scene, expert_poses
from slhsp.envs.alfred.trial import Trial, parse_object_position

if TYPE_CHECKING:
    from slhsp.envs.alfred.view import View

OPEN, ON, HOT, COLD, CLEAN, DIRTY, FILLED, NONEMPTY = range(8)
FLAG_NAMES: tuple[str, ...] = ("open", "on", "hot", "cold", "clean", "dirty", "filled", "nonempty")
"""Columns of ``State.flags``: the per-object state bits."""
MAX_DEPTH = 6
"""Deepest nesting of containers (an egg in a bowl in a fridge is depth 2)."""
VIEW_CACHE_SIZE = 4096
"""Views kept per state before the cache starts afresh."""


@dataclass
class State:
    """Everything that changes during one task; ``copy()`` makes an independent state."""

    scene: Scene
    ids: list[str]
    classes: np.ndarray  # [N] int16 class ids
    positions: np.ndarray  # [N, 3] metres
    flags: np.ndarray  # [N, 8] uint8, columns FLAG_NAMES
    parent: np.ndarray  # [N] int64 receptacle index, -1 none
    active: np.ndarray  # [N] bool: False for sliced objects and pieces not yet cut
    moved: np.ndarray  # [N] bool: picked up at least once since the start
    pieces: dict[int, tuple[int, ...]]  # sliceable object -> its piece slots
    faucet_of: dict[int, int]  # sink basin -> the faucet that runs into it
    index_of: dict[str, int]  # objectId -> index (shared between copies)
    parent_class1: np.ndarray  # [N + 1] class id + 1 of each object, 0 at index -1 (no parent)
    cell: int
    rotation: int
    horizon: int
    held: int = -1
    last_failed: bool = False
    last_target: int = -1
    """The object the last successful interaction acted on (-1 after navigation)."""
    preferred: tuple[int, ...] = ()
    """Objects a navigator chose for the next interactions: tried first when in reach."""
    trial_aims: dict[tuple[int, int, int], tuple[tuple[str, bool], ...]] = field(
        default_factory=dict
    )
    """Like ``Scene.aims``, from this trial's expert only; tried before the scene's aims."""
    version: int = 0
    """Bumped by every change that can alter what the agent sees (not by its own motion)."""
    _masks_version: int = field(default=-1, repr=False)
    _hidden: np.ndarray | None = field(default=None, repr=False)
    _carried: np.ndarray | None = field(default=None, repr=False)
    _candidates: np.ndarray | None = field(default=None, repr=False)
    _candidates_version: int = field(default=-1, repr=False)
    _views: dict[tuple[int, int, int], View] = field(default_factory=dict, repr=False)
    _views_version: int = field(default=-1, repr=False)
    _shared_views: dict[tuple[int, int, int], View] | None = field(default=None, repr=False)
    _shared_version: int = field(default=-1, repr=False)

    @property
    def num_objects(self) -> int:
        """Number of object slots (static, movable and piece slots)."""
        return len(self.ids)

    @property
    def agent_xz(self) -> tuple[float, float]:
        """The agent's position in metres."""
        gx, gz = self.scene.cells[self.cell]
        return float(gx) * GRID, float(gz) * GRID

    @property
    def camera_y(self) -> float:
        """Camera height in metres."""
        return self.scene.agent_y + CAMERA_HEIGHT

    def changed(self) -> None:
        """Record that objects moved or changed state."""
        self.version += 1

    def copy(self) -> State:
        """An independent copy (the scene stays shared; views computed so far are reused)."""
        if self._shared_views is not None and self.version == self._shared_version:
            views, views_valid = self._shared_views, True
        else:
            views, views_valid = self._views, self._views_version == self.version
        return State(
            scene=self.scene,
            ids=self.ids,
            classes=self.classes,
            positions=self.positions.copy(),
            flags=self.flags.copy(),
            parent=self.parent.copy(),
            active=self.active.copy(),
            moved=self.moved.copy(),
            pieces=self.pieces,
            faucet_of=self.faucet_of,
            index_of=self.index_of,
            parent_class1=self.parent_class1,
            cell=self.cell,
            rotation=self.rotation,
            horizon=self.horizon,
            held=self.held,
            last_failed=self.last_failed,
            preferred=self.preferred,
            trial_aims=self.trial_aims,
            version=self.version,
            _shared_views=views if views_valid else None,
            _shared_version=self.version,
            _masks_version=self._masks_version,
            _hidden=self._hidden,
            _carried=self._carried,
            _candidates=self._candidates,
            _candidates_version=self._candidates_version,
        )

    def masks(self) -> tuple[np.ndarray, np.ndarray]:
        """(hidden, carried): inside a closed container; held or inside the held object."""
        if self._masks_version != self.version or self._hidden is None:
            self._hidden, self._carried = self._compute_masks()
            self._masks_version = self.version
        return self._hidden, self._carried  # type: ignore[return-value]

    def visible_candidates(self) -> np.ndarray:
        """Indices of the movable objects that can be seen from somewhere: active, not
        carried, not inside a closed container."""
        hidden, carried = self.masks()
        if self._candidates is None or self._candidates_version != self.version:
            movable = IS_MOVABLE[self.classes] & self.active & ~hidden & ~carried
            self._candidates = np.flatnonzero(movable)
            self._candidates_version = self.version
        return self._candidates

    def _compute_masks(self) -> tuple[np.ndarray, np.ndarray]:
        count = self.num_objects
        hidden = np.zeros(count, dtype=bool)
        carried = np.zeros(count, dtype=bool)
        if self.held >= 0:
            carried[self.held] = True
        closed = IS_OPENABLE[self.classes] & (self.flags[:, OPEN] == 0)
        current = self.parent.copy()
        for _ in range(MAX_DEPTH):
            valid = current >= 0
            if not valid.any():
                break
            safe = np.where(valid, current, 0)
            hidden |= valid & closed[safe]
            if self.held >= 0:
                carried |= valid & (safe == self.held)
            current = np.where(valid, self.parent[safe], -1)
        inside = self.parent[self.active & (self.parent >= 0)]
        self.flags[:, NONEMPTY] = np.bincount(inside, minlength=count)[:count] > 0
        return hidden, carried

    def forget_views(self) -> None:
        """Drop the cached views (for measuring the uncached cost)."""
        self._views, self._views_version, self._shared_views = {}, -1, None

    def contents(self, container: int) -> list[int]:
        """Every object inside ``container``, at any depth."""
        found: list[int] = []
        frontier = [container]
        while frontier:
            children = np.flatnonzero(np.isin(self.parent, frontier) & self.active)
            frontier = [int(c) for c in children if c not in found]
            found.extend(frontier)
        return found

    def view(self) -> View:
        """What the agent sees now. Views are kept per pose until objects change (a revisited
        pose costs a dictionary look-up); copies of one state share the views of the objects'
        state they started from (so the resets of a trial share them)."""
        if self._shared_views is not None and self.version == self._shared_version:
            views = self._shared_views
        else:
            if self._views_version != self.version:
                self._views = {}
                self._views_version = self.version
            views = self._views
        key = (self.cell, self.rotation, self.horizon)
        view = views.get(key)
        if view is None:
            from slhsp.envs.alfred.view import compute_view

            view = compute_view(self)
            if len(views) < VIEW_CACHE_SIZE:
                views[key] = view
        return view

    def class_name(self, index: int) -> str:
        """Class name of object ``index``."""
        return CLASSES[int(self.classes[index])]

    def where(self, index: int) -> str:
        """Where object ``index`` is: 'held', 'carried', 'gone', 'free' or 'in <id>'."""
        if not self.active[index]:
            return "gone"
        if index == self.held:
            return "held"
        if self.masks()[1][index]:
            return "carried"
        parent = int(self.parent[index])
        return "free" if parent < 0 else f"in {self.ids[parent]}"


def initial_state(scene: Scene, trial: Trial) -> State:
    """The state at the start of ``trial`` in its (already built) ``scene``."""
    ids = list(scene.static_ids)
    classes = [CLASSES[int(c)] for c in scene.static_classes]
    positions = [tuple(p) for p in scene.static_positions]
    referenced = _referenced_movable_ids(trial)
    for pose in trial.object_poses:
        object_id = _match_id(referenced, pose.cls, pose.position)
        if object_id is None or object_id in ids:
            x, y, z = pose.position
            object_id = f"{pose.cls}|{x:+06.2f}|{y:+06.2f}|{z:+06.2f}"
            while object_id in ids:  # two poses rounding to one id: keep both objects
                object_id += "'"
        ids.append(object_id)
        classes.append(pose.cls)
        positions.append(pose.position)
    for object_id in sorted(set(referenced) - set(ids)):  # referenced but not posed
        ids.append(object_id)
        classes.append(object_class(object_id))
        positions.append(parse_object_position(object_id))
    movable_end = len(ids)
    pieces: dict[int, tuple[int, ...]] = {}
    for index in range(scene.num_static, movable_end):
        if classes[index] in SLICES:
            piece_class, count = SLICES[classes[index]]
            slots = []
            for k in range(count):
                slots.append(len(ids))
                ids.append(f"{ids[index]}|{piece_class}_{k}")
                classes.append(piece_class)
                positions.append(positions[index])
            pieces[index] = tuple(slots)

    count = len(ids)
    position_array = np.array(positions, dtype=np.float64).reshape(count, 3)
    parents = infer_parents(scene, trial, ids[:movable_end], classes[:movable_end],
                            position_array[:movable_end])  # fmt: skip
    parent = np.full(count, -1, dtype=np.int64)
    parent[:movable_end] = parents
    active = np.ones(count, dtype=bool)
    active[movable_end:] = False
    flags = np.zeros((count, len(FLAG_NAMES)), dtype=np.uint8)
    class_ids = np.array([CLASS_ID[c] for c in classes], dtype=np.int16)
    _initial_flags(trial, ids, classes, flags, parents)

    init = trial.init_pose
    cell = scene.cell_of(to_grid(init.x), to_grid(init.z))
    if cell < 0:
        raise ValueError(f"{trial.path}: scene.init_action: start cell is not reachable")
    horizon = round(init.horizon)
    state = State(
        scene=scene,
        ids=ids,
        classes=class_ids,
        positions=position_array,
        flags=flags,
        parent=parent,
        active=active,
        moved=np.zeros(count, dtype=bool),
        pieces=pieces,
        faucet_of=_basin_faucets(classes, position_array, scene.num_static),
        index_of={object_id: i for i, object_id in enumerate(ids)},
        parent_class1=np.append(class_ids + 1, 0).astype(np.uint8),
        cell=cell,
        rotation=rotation_index(init.rotation),
        horizon=min(max(horizon, HORIZON_MIN), HORIZON_MAX),
        trial_aims=_trial_aims(scene, trial),
    )
    state.masks()
    return state


def _trial_aims(
    scene: Scene, trial: Trial
) -> dict[tuple[int, int, int], tuple[tuple[str, bool], ...]]:
    """(cell, rotation, horizon) -> the objects this trial's expert acted on from that pose
    (with whether each had been picked up before), in the expert's order."""
    aims: dict[tuple[int, int, int], list[tuple[str, bool]]] = {}
    picked: set[str] = set()
    for action, (gx, gz, rotation, horizon) in zip(trial.low_actions, expert_poses(trial),
                                                   strict=False):  # fmt: skip
        target = action.target_id
        cell = scene.cell_of(gx, gz)
        if target is None or cell < 0:
            continue
        aimed = aims.setdefault((cell, rotation, horizon), [])
        if (target, target in picked) not in aimed:
            aimed.append((target, target in picked))
        if action.action == "PickupObject":
            picked.add(target)
    return {pose: tuple(ids) for pose, ids in aims.items()}


def _referenced_movable_ids(trial: Trial) -> list[str]:
    """Ids of whole movable objects that the plan names (pieces, ``A|x|y|z|Piece_k``, excluded)."""
    seen: dict[str, None] = {}
    named = [(a.object_id, a.receptacle_id) for a in trial.low_actions]
    named += [(s.target_id, s.receptacle_id) for s in trial.subgoals]
    for pair in named:
        for object_id in pair:
            if object_id and object_id.count("|") == 3 and object_class(object_id) in MOVABLE:
                seen.setdefault(object_id)
    return list(seen)


def _match_id(referenced: list[str], cls: str, position: tuple[float, float, float]) -> str | None:
    for object_id in referenced:
        if object_class(object_id) != cls:
            continue
        numbers = parse_object_position(object_id)
        if all(abs(a - b) <= MATCH_TOLERANCE for a, b in zip(numbers, position, strict=True)):
            return object_id
    return None


def _initial_flags(
    trial: Trial, ids: list[str], classes: list[str], flags: np.ndarray, parents: list[int]
) -> None:
    """Initial open/on/dirty bits. An openable object starts open when the expert's first use
    of it is a close, a put into it, or taking its contents out (open shelves are Cabinets
    too); it starts closed when that first use is an open."""
    index = {object_id: i for i, object_id in enumerate(ids)}
    for i, cls in enumerate(classes):
        if cls in OPEN_AT_START:
            flags[i, OPEN] = 1
        if trial.dirty_and_empty and cls in DIRTYABLE:
            flags[i, DIRTY] = 1
    on_types = {cls for cls, is_on in trial.toggles if is_on}
    for i, cls in enumerate(classes):
        if cls in TOGGLEABLE and cls in on_types:
            flags[i, ON] = 1
    decided: set[int] = set()
    picked: set[int] = set()

    def decide(i: int | None, is_open: bool) -> None:
        if i is not None and i >= 0 and i not in decided and classes[i] in OPENABLE:
            flags[i, OPEN] = int(is_open)
            decided.add(i)

    for action in trial.low_actions:
        i = index.get(action.object_id or "")
        if action.action in ("OpenObject", "CloseObject"):
            decide(i, action.action == "CloseObject")
        elif action.action == "PutObject":
            decide(index.get(action.receptacle_id or ""), True)
        elif action.action == "PickupObject" and i is not None and i not in picked:
            picked.add(i)
            if i < len(parents):
                decide(parents[i], True)
    decided.clear()
    for action in trial.low_actions:
        i = index.get(action.object_id or "")
        if i is None or i in decided:
            continue
        if action.action in ("ToggleObjectOn", "ToggleObjectOff"):
            flags[i, ON] = 1 if action.action == "ToggleObjectOff" else 0
            decided.add(i)


def _basin_faucets(classes: list[str], positions: np.ndarray, num_static: int) -> dict[int, int]:
    """Each sink basin's nearest faucet (a double sink shares the one faucet the data shows)."""
    faucets = [i for i in range(num_static) if classes[i] == "Faucet"]
    result = {}
    for i in range(num_static):
        if classes[i] == "SinkBasin" and faucets:
            distance = np.linalg.norm(positions[faucets] - positions[i], axis=1)
            result[i] = faucets[int(distance.argmin())]
    return result
