"""Read and validate one ALFRED ``traj_data.json`` into a typed :class:`Trial`.

Accepts the full ALFRED release (with per-frame ``images`` and interaction masks) and the
stripped files of ``../shared/alfred`` alike: only the fields the simulator needs are read and
everything else is ignored. Test trials (no ``plan``, ``task_type`` or ``pddl_params``) read as
trials without a plan. Every problem raises :class:`TrialError` naming the file and the field
(``.../traj_data.json: plan.low_actions[12].api_action.objectId: unknown object type 'Foo'``).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, TypeVar

from slhsp.envs.alfred.objects import CLASS_ID, lookup_class, object_class
from slhsp.envs.alfred.paths import TrialRef

Vec3 = tuple[float, float, float]
T = TypeVar("T")

NAVIGATION_ACTIONS: tuple[str, ...] = (
    "MoveAhead",
    "RotateLeft",
    "RotateRight",
    "LookUp",
    "LookDown",
)
INTERACTION_ACTIONS: tuple[str, ...] = (
    "PickupObject",
    "PutObject",
    "OpenObject",
    "CloseObject",
    "ToggleObjectOn",
    "ToggleObjectOff",
    "SliceObject",
)
SUBGOAL_KINDS: tuple[str, ...] = (
    "GotoLocation",
    "PickupObject",
    "PutObject",
    "CoolObject",
    "HeatObject",
    "CleanObject",
    "SliceObject",
    "ToggleObject",
)
TASK_TYPES: tuple[str, ...] = (
    "pick_and_place_simple",
    "pick_two_obj_and_place",
    "look_at_obj_in_light",
    "pick_heat_then_place_in_recep",
    "pick_cool_then_place_in_recep",
    "pick_clean_then_place_in_recep",
    "pick_and_place_with_movable_recep",
)


class TrialError(ValueError):
    """A ``traj_data.json`` is unreadable or breaks the expected format (names file and field)."""


@dataclass(frozen=True)
class ObjectPose:
    """One movable object of ``scene.object_poses``: its name, class and position (metres)."""

    name: str
    cls: str
    position: Vec3


@dataclass(frozen=True)
class LowAction:
    """One expert low-level action (``plan.low_actions[t]``).

    ``object_id`` is the object acted on (for ``PutObject``: the held object), ``receptacle_id``
    the receptacle of a ``PutObject``; both None for navigation. ``subgoal`` is its ``high_idx``.
    """

    action: str
    subgoal: int
    object_id: str | None = None
    receptacle_id: str | None = None

    @property
    def target_id(self) -> str | None:
        """The object the action names: the receptacle for ``PutObject``, else ``object_id``."""
        return self.receptacle_id if self.action == "PutObject" else self.object_id


@dataclass(frozen=True)
class Subgoal:
    """One real subgoal of ``plan.high_pddl`` (the final NoOp is dropped).

    ``target`` is the class acted upon (the object picked, put, heated, cooled, cleaned, sliced
    or toggled; the destination class for GotoLocation); ``receptacle`` is the class it goes
    into for PutObject, or the appliance for Heat (Microwave), Cool (Fridge) and Clean
    (SinkBasin). ``location`` is the GotoLocation end pose in grid units (x, z, rotation index,
    horizon degrees).
    """

    index: int
    kind: str
    args: tuple[str, ...]
    target: str
    target_id: str | None = None
    receptacle: str | None = None
    receptacle_id: str | None = None
    location: tuple[int, int, int, int] | None = None
    source: tuple[str, Vec3] | None = None
    """The ``coordinateReceptacleObjectId`` of a pickup: the class and position of the
    receptacle the object was taken from."""


@dataclass(frozen=True)
class Annotation:
    """One human annotation: the goal text and one description per subgoal."""

    task_desc: str
    high_descs: tuple[str, ...]


@dataclass(frozen=True)
class PddlParams:
    """The task parameters (``pddl_params``); empty strings where a task type has no such role."""

    object_target: str
    parent_target: str
    toggle_target: str
    mrecep_target: str
    object_sliced: bool


@dataclass(frozen=True)
class InitPose:
    """The agent's start (``scene.init_action``): metres, yaw degrees, camera pitch degrees."""

    x: float
    y: float
    z: float
    rotation: float
    horizon: float


@dataclass(frozen=True)
class Trial:
    """One ALFRED trial: the scene set-up, the task and (except for tests) the expert plan."""

    ref: TrialRef
    path: Path
    task_id: str
    floor_plan: str
    init_pose: InitPose
    object_poses: tuple[ObjectPose, ...]
    toggles: tuple[tuple[str, bool], ...]
    dirty_and_empty: bool
    annotations: tuple[Annotation, ...]
    task_type: str | None = None
    pddl: PddlParams | None = None
    subgoals: tuple[Subgoal, ...] = ()
    low_actions: tuple[LowAction, ...] = ()

    @property
    def has_plan(self) -> bool:
        """Whether the trial carries an expert plan (train and valid; not tests)."""
        return bool(self.low_actions)

    def subgoal_spans(self) -> list[tuple[int, int]]:
        """(first, last) low-action index of each subgoal (inclusive)."""
        spans: list[list[int]] = [[-1, -1] for _ in self.subgoals]
        for t, action in enumerate(self.low_actions):
            span = spans[action.subgoal]
            if span[0] < 0:
                span[0] = t
            span[1] = t
        return [(first, last) for first, last in spans]

    def subgoals_within(self, start: int, end: int) -> list[Subgoal]:
        """The subgoals whose low actions all lie in steps ``start..end`` (inclusive)."""
        return [
            subgoal
            for subgoal, (first, last) in zip(self.subgoals, self.subgoal_spans(), strict=True)
            if start <= first and last <= end
        ]


def parse_object_position(object_id: str) -> Vec3:
    """The (x, y, z) metres written in an objectId (``Type|x|y|z[|...]``)."""
    parts = object_id.split("|")
    return (float(parts[1]), float(parts[2]), float(parts[3]))


def read_trial(path: str | Path, ref: TrialRef | None = None) -> Trial:
    """Read and validate the ``traj_data.json`` at ``path``; ``ref`` says where it lives."""
    path = Path(path)
    if ref is None:
        ref = TrialRef(split="", task=path.parent.parent.name, trial=path.parent.name)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise TrialError(f"{path}: cannot read: {error}") from error
    except UnicodeDecodeError as error:
        raise TrialError(f"{path}: not UTF-8 text: {error}") from error
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as error:
        raise TrialError(
            f"{path}: not valid JSON (truncated file?): {error.msg} at line {error.lineno} "
            f"column {error.colno}"
        ) from error
    return _Reader(path).trial(raw, ref)


class _Reader:
    """Walks the json, naming the field of every problem."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, field: str, message: str) -> TrialError:
        return TrialError(f"{self.path}: {field}: {message}")

    def get(self, obj: Any, key: str, field: str, kind: type | tuple[type, ...]) -> Any:
        if not isinstance(obj, dict):
            raise self.fail(field, f"expected an object, found {type(obj).__name__}")
        if key not in obj:
            raise self.fail(f"{field}.{key}" if field else key, "missing field")
        value = obj[key]
        where = f"{field}.{key}" if field else key
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            return float(value)
        if not isinstance(value, kind) or (kind is not bool and isinstance(value, bool)):
            expected = (
                kind.__name__ if isinstance(kind, type) else "/".join(k.__name__ for k in kind)
            )
            raise self.fail(where, f"expected {expected}, found {type(value).__name__}")
        return value

    def items(
        self, obj: Any, key: str, field: str, parse: Callable[[Any, str], T]
    ) -> tuple[T, ...]:
        values = self.get(obj, key, field, list)
        where = f"{field}.{key}" if field else key
        return tuple(parse(value, f"{where}[{i}]") for i, value in enumerate(values))

    def object_id(self, value: Any, field: str) -> str:
        if not isinstance(value, str):
            raise self.fail(field, f"expected an objectId string, found {type(value).__name__}")
        parts = value.split("|")
        if len(parts) < 4:
            raise self.fail(field, f"malformed objectId {value!r} (expected Type|x|y|z)")
        try:
            parse_object_position(value)
        except ValueError:
            raise self.fail(field, f"malformed objectId {value!r} (bad coordinates)") from None
        cls = object_class(value)
        if cls not in CLASS_ID:
            raise self.fail(field, f"unknown object type {cls!r} in {value!r}")
        return value

    def object_type(self, value: Any, field: str) -> str:
        if not isinstance(value, str) or value not in CLASS_ID:
            raise self.fail(field, f"unknown object type {value!r}")
        return value

    def trial(self, raw: Any, ref: TrialRef) -> Trial:
        if not isinstance(raw, dict):
            raise self.fail("(top level)", f"expected an object, found {type(raw).__name__}")
        scene = self.get(raw, "scene", "", dict)
        floor_plan = self.get(scene, "floor_plan", "scene", str)
        init = self.get(scene, "init_action", "scene", dict)
        init_pose = InitPose(
            *(self.get(init, key, "scene.init_action", float) for key in ("x", "y", "z")),
            rotation=self.get(init, "rotation", "scene.init_action", float),
            horizon=self.get(init, "horizon", "scene.init_action", float),
        )
        poses = _fast_poses(scene.get("object_poses")) or self.items(
            scene, "object_poses", "scene", self.object_pose
        )
        toggles = (
            self.items(scene, "object_toggles", "scene", self.toggle)
            if "object_toggles" in scene
            else ()
        )
        dirty = (
            self.get(scene, "dirty_and_empty", "scene", bool)
            if "dirty_and_empty" in scene
            else False
        )
        annotations = self.items(
            self.get(raw, "turk_annotations", "", dict), "anns", "turk_annotations", self.annotation
        )
        trial = Trial(
            ref=ref,
            path=self.path,
            task_id=self.get(raw, "task_id", "", str),
            floor_plan=floor_plan,
            init_pose=init_pose,
            object_poses=poses,
            toggles=toggles,
            dirty_and_empty=dirty,
            annotations=annotations,
        )
        if "plan" not in raw:
            return trial
        task_type = self.get(raw, "task_type", "", str)
        if task_type not in TASK_TYPES:
            raise self.fail("task_type", f"unknown task type {task_type!r}")
        plan = self.get(raw, "plan", "", dict)
        subgoals = self.subgoals(plan)
        low = _fast_low_actions(plan.get("low_actions")) or self.items(
            plan, "low_actions", "plan", self.low_action
        )
        if not low:
            raise self.fail("plan.low_actions", "empty plan")
        used = sorted({a.subgoal for a in low})
        if used != list(range(len(subgoals))):
            raise self.fail(
                "plan.low_actions",
                f"high_idx values {used[:3]}...{used[-3:]} do not cover the "
                f"{len(subgoals)} subgoals of plan.high_pddl in order",
            )
        return replace(
            trial,
            task_type=task_type,
            pddl=self.pddl(self.get(raw, "pddl_params", "", dict)),
            subgoals=subgoals,
            low_actions=low,
        )

    def object_pose(self, value: Any, field: str) -> ObjectPose:
        name = self.get(value, "objectName", field, str)
        cls = name.rsplit("_", 1)[0]
        if cls not in CLASS_ID:
            raise self.fail(f"{field}.objectName", f"unknown object type {cls!r} in {name!r}")
        position = self.get(value, "position", field, dict)
        xyz = tuple(self.get(position, k, f"{field}.position", float) for k in ("x", "y", "z"))
        return ObjectPose(name=name, cls=cls, position=xyz)  # type: ignore[arg-type]

    def toggle(self, value: Any, field: str) -> tuple[str, bool]:
        cls = self.object_type(self.get(value, "objectType", field, str), f"{field}.objectType")
        return cls, self.get(value, "isOn", field, bool)

    def annotation(self, value: Any, field: str) -> Annotation:
        descs = self.get(value, "high_descs", field, list)
        for i, desc in enumerate(descs):
            if not isinstance(desc, str):
                raise self.fail(f"{field}.high_descs[{i}]", "expected a string")
        return Annotation(
            task_desc=self.get(value, "task_desc", field, str), high_descs=tuple(descs)
        )

    def pddl(self, value: dict[str, Any]) -> PddlParams:
        field = "pddl_params"
        texts = {}
        for key in ("object_target", "parent_target", "toggle_target", "mrecep_target"):
            text = self.get(value, key, field, str)
            if text and text not in CLASS_ID:
                raise self.fail(f"{field}.{key}", f"unknown object type {text!r}")
            texts[key] = text
        return PddlParams(**texts, object_sliced=self.get(value, "object_sliced", field, bool))

    def low_action(self, value: Any, field: str) -> LowAction:
        api = self.get(value, "api_action", field, dict)
        where = f"{field}.api_action"
        action = self.get(api, "action", where, str)
        subgoal = self.get(value, "high_idx", field, int)
        if action in NAVIGATION_ACTIONS:
            return LowAction(action=action, subgoal=subgoal)
        if action not in INTERACTION_ACTIONS:
            raise self.fail(f"{where}.action", f"unknown action {action!r}")
        object_id = self.object_id(self.get(api, "objectId", where, str), f"{where}.objectId")
        receptacle_id = None
        if action == "PutObject":
            receptacle_id = self.object_id(
                self.get(api, "receptacleObjectId", where, str), f"{where}.receptacleObjectId"
            )
        return LowAction(action, subgoal, object_id, receptacle_id)

    def subgoals(self, plan: dict[str, Any]) -> tuple[Subgoal, ...]:
        entries = self.get(plan, "high_pddl", "plan", list)
        low = self.get(plan, "low_actions", "plan", list)
        subgoals = []
        for i, entry in enumerate(entries):
            field = f"plan.high_pddl[{i}]"
            discrete = self.get(entry, "discrete_action", field, dict)
            kind = self.get(discrete, "action", f"{field}.discrete_action", str)
            if kind == "NoOp":
                if i != len(entries) - 1:
                    raise self.fail(f"{field}.discrete_action.action", "NoOp before the end")
                break
            if kind not in SUBGOAL_KINDS:
                raise self.fail(f"{field}.discrete_action.action", f"unknown subgoal {kind!r}")
            args = self.get(discrete, "args", f"{field}.discrete_action", list)
            planner = self.get(entry, "planner_action", field, dict)
            own_low = [a for a in low if isinstance(a, dict) and a.get("high_idx") == i]
            subgoals.append(self.subgoal(i, kind, args, planner, own_low, field))
        return tuple(subgoals)

    def subgoal(
        self,
        index: int,
        kind: str,
        args: Sequence[Any],
        planner: dict[str, Any],
        own_low: list[dict[str, Any]],
        field: str,
    ) -> Subgoal:
        where = f"{field}.planner_action"
        names = tuple(str(a) for a in args)
        if kind == "GotoLocation":
            target = lookup_class(names[0]) if names else None
            if target is None:
                raise self.fail(f"{field}.discrete_action.args", f"unknown object {names!r}")
            location = self.get(planner, "location", where, str)
            parts = location.split("|")
            try:
                x, z, rotation, horizon = (int(float(p)) for p in parts[1:5])
            except ValueError:
                raise self.fail(f"{where}.location", f"malformed location {location!r}") from None
            return Subgoal(index, kind, names, target, location=(x, z, rotation % 4, horizon))
        object_id = self.object_id(self.get(planner, "objectId", where, str), f"{where}.objectId")
        source = None
        if "coordinateReceptacleObjectId" in planner:
            source = self.coordinate(planner["coordinateReceptacleObjectId"], where)
        if kind in ("PickupObject", "SliceObject", "ToggleObject"):
            return Subgoal(
                index, kind, names, object_class(object_id), object_id,
                source=source if kind == "PickupObject" else None,
            )  # fmt: skip
        if kind == "PutObject":
            receptacle_id = self.object_id(
                self.get(planner, "receptacleObjectId", where, str), f"{where}.receptacleObjectId"
            )
            return Subgoal(
                index, kind, names, object_class(object_id), object_id,
                object_class(receptacle_id), receptacle_id,
            )  # fmt: skip
        # Heat, Cool, Clean: the planner objectId is the appliance; the object is the one the
        # subgoal puts into it (cleanObjectId names the unsliced parent of a cleaned piece).
        puts = [a["api_action"] for a in own_low if a["api_action"].get("action") == "PutObject"]
        if puts:
            target_id = self.object_id(puts[0].get("objectId"), f"{field} (PutObject objectId)")
        elif kind == "CleanObject" and "cleanObjectId" in planner:
            target_id = self.object_id(planner["cleanObjectId"], f"{where}.cleanObjectId")
        else:
            raise self.fail(field, f"{kind} without a PutObject low action")
        return Subgoal(
            index, kind, names, object_class(target_id), target_id,
            object_class(object_id), object_id,
        )  # fmt: skip

    def coordinate(self, value: Any, field: str) -> tuple[str, Vec3]:
        where = f"{field}.coordinateReceptacleObjectId"
        if not (isinstance(value, list) and len(value) == 2 and isinstance(value[1], list)):
            raise self.fail(where, "expected [type, [x, x, z, z, y, y]]")
        cls = self.object_type(value[0], where)
        box = value[1]
        if len(box) != 6 or not all(isinstance(v, int | float) for v in box):
            raise self.fail(where, "expected six numbers")
        return cls, (box[0] * 0.25, box[4] * 0.25, box[2] * 0.25)


# Fast paths for the two long lists of a trial. They accept exactly what the validating reader
# accepts and return None on anything unexpected, so that the validating reader can name the
# field at fault.
_FAST_ERRORS = (KeyError, TypeError, ValueError, AttributeError, IndexError)


def _fast_poses(values: Any) -> tuple[ObjectPose, ...] | None:
    try:
        poses = []
        for value in values:
            name = value["objectName"]
            cls = name.rsplit("_", 1)[0]
            position = value["position"]
            xyz = (position["x"], position["y"], position["z"])
            if cls not in CLASS_ID or not all(type(v) in (float, int) for v in xyz):
                return None
            poses.append(ObjectPose(name, cls, (float(xyz[0]), float(xyz[1]), float(xyz[2]))))
        return tuple(poses) or None
    except _FAST_ERRORS:
        return None


def _fast_id(object_id: Any) -> bool:
    if type(object_id) is not str:
        return False
    parts = object_id.split("|")
    if len(parts) < 4:
        return False
    float(parts[1]), float(parts[2]), float(parts[3])
    return object_class(object_id) in CLASS_ID


def _fast_low_actions(values: Any) -> tuple[LowAction, ...] | None:
    try:
        actions = []
        for value in values:
            api = value["api_action"]
            action = api["action"]
            subgoal = value["high_idx"]
            if type(subgoal) is not int:
                return None
            if action in NAVIGATION_ACTIONS:
                actions.append(LowAction(action, subgoal))
                continue
            if action not in INTERACTION_ACTIONS:
                return None
            object_id = api["objectId"]
            receptacle_id = api["receptacleObjectId"] if action == "PutObject" else None
            if not _fast_id(object_id) or (
                receptacle_id is not None and not _fast_id(receptacle_id)
            ):
                return None
            actions.append(LowAction(action, subgoal, object_id, receptacle_id))
        return tuple(actions) or None
    except _FAST_ERRORS:
        return None
