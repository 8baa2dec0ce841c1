"""The 13 ALFRED low-level actions on a :class:`~slhsp.envs.alfred.state.State`.

:func:`execute` never raises on a bad action: it returns the reason of a failure ('' on
success) and leaves the state unchanged. An interaction names an object class; it acts on the
nearest instance of that class in reach to which the action applies (MOCA's object-centric
localisation, where the mask is that of the predicted class). Physics (README rules):

- MoveAhead: one cell along the facing direction, onto a reachable cell only;
  RotateLeft/Right: 90 degrees; LookUp/LookDown: 15 degrees within [-30, 60].
- PickupObject: hands empty; the object must be movable and visible (not in a closed container);
  its contents come with it.
- PutObject: into/onto a receptacle in reach that is open or does not open; the object (with its
  contents) lands in front of the agent, in its line of sight (or at the position of a movable
  receptacle). Into a sink basin under a running faucet it is cleaned at once.
- OpenObject/CloseObject: openable objects; closing a Fridge cools its contents; opening a
  running Microwave switches it off. Hot, cold and clean are marks of what was done to an object
  (as ALFRED tracks heated, cooled and cleaned objects): cooling a heated object keeps it hot.
- ToggleObjectOn/Off: toggleable objects; switching on a closed Microwave heats its contents (an
  open one does not start); switching on a Faucet cleans (and fills, if fillable) the contents
  of its sink basin.
- SliceObject: a Knife or ButterKnife in hand; replaces a sliceable object by its pieces at its
  position and in its receptacle (an Egg cracks).
- Stop: always succeeds (the environment ends the episode).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from slhsp.data.episode import NO_ARGUMENT
from slhsp.envs.alfred.geometry import FACING, HORIZON_MAX, HORIZON_MIN, HORIZON_STEP
from slhsp.envs.alfred.objects import (
    CLASS_ID,
    CLASSES,
    FILLABLE,
    IS_KNIFE,
    IS_MOVABLE,
    IS_OPENABLE,
    IS_RECEPTACLE,
    IS_SLICEABLE,
    IS_TOGGLEABLE,
    NUM_CLASSES,
    human_name,
)
from slhsp.envs.alfred.state import CLEAN, COLD, DIRTY, FILLED, HOT, ON, OPEN, State

ACTIONS: tuple[str, ...] = (
    "MoveAhead",
    "RotateLeft",
    "RotateRight",
    "LookUp",
    "LookDown",
    "PickupObject",
    "PutObject",
    "OpenObject",
    "CloseObject",
    "ToggleObjectOn",
    "ToggleObjectOff",
    "SliceObject",
    "Stop",
)
"""Action ids, in the order fixed for the whole project."""
ACTION_ID: dict[str, int] = {name: i for i, name in enumerate(ACTIONS)}
(
    MOVE_AHEAD,
    ROTATE_LEFT,
    ROTATE_RIGHT,
    LOOK_UP,
    LOOK_DOWN,
    PICKUP,
    PUT,
    OPEN_OBJECT,
    CLOSE_OBJECT,
    TOGGLE_ON,
    TOGGLE_OFF,
    SLICE,
    STOP,
) = range(len(ACTIONS))
INTERACTIONS: frozenset[int] = frozenset(range(PICKUP, STOP))
"""Ids of the seven actions that name an object class."""


def _affordances() -> np.ndarray:
    table = np.ones((len(ACTIONS), len(IS_MOVABLE)), dtype=bool)
    for actions, mask in (
        ((PICKUP,), IS_MOVABLE),
        ((PUT,), IS_RECEPTACLE),
        ((OPEN_OBJECT, CLOSE_OBJECT), IS_OPENABLE),
        ((TOGGLE_ON, TOGGLE_OFF), IS_TOGGLEABLE),
        ((SLICE,), IS_SLICEABLE),
    ):
        for action in actions:
            table[action] = mask
    return table


AFFORDANCES = _affordances()
"""bool [actions, classes]: the object classes each interaction can ever act on (movable for
PickupObject, receptacles for PutObject, openable, toggleable, sliceable); every class for the
actions that name none."""

PUT_DISTANCE = (0.3, 1.0)
PUT_MAX_ANGLE = 25.0
_MICROWAVE, _FRIDGE, _FAUCET = CLASS_ID["Microwave"], CLASS_ID["Fridge"], CLASS_ID["Faucet"]
_SINK_BASIN = CLASS_ID["SinkBasin"]
_FILLABLE = frozenset(CLASS_ID[name] for name in FILLABLE)


def execute(state: State, action: int, argument: int = NO_ARGUMENT) -> str:
    """Apply ``action`` (with object class ``argument`` for interactions); '' or the reason it
    failed."""
    if action == MOVE_AHEAD:
        target = int(state.scene.neighbors[state.cell, state.rotation])
        if target < 0:
            return "blocked: no free floor ahead"
        state.cell = target
        return ""
    if action == ROTATE_LEFT:
        state.rotation = (state.rotation - 1) % 4
        return ""
    if action == ROTATE_RIGHT:
        state.rotation = (state.rotation + 1) % 4
        return ""
    if action == LOOK_UP:
        if state.horizon - HORIZON_STEP < HORIZON_MIN:
            return "cannot look further up"
        state.horizon -= HORIZON_STEP
        return ""
    if action == LOOK_DOWN:
        if state.horizon + HORIZON_STEP > HORIZON_MAX:
            return "cannot look further down"
        state.horizon += HORIZON_STEP
        return ""
    if action == STOP:
        return ""
    if action not in INTERACTIONS:
        return f"unknown action id {action}"
    if not 0 <= argument < NUM_CLASSES:
        return f"{ACTIONS[action]} needs an object class (got {argument})"
    return _INTERACTIONS[action](state, argument)


def _name(state: State, index: int) -> str:
    return human_name(CLASSES[int(state.classes[index])])


def resolve(state: State, class_id: int, applies: Callable[[int], str]) -> tuple[int, str]:
    """The first object of ``class_id`` in reach (the one a navigator chose, else the aimed one,
    else the one nearest the view centre) for which ``applies`` returns '' (and ''), or (-1,
    the reason for the first one)."""
    reach = state.view().reach
    matches = reach[state.classes[reach] == class_id]
    if state.preferred and matches.size > 1:
        chosen = np.isin(matches, state.preferred)
        matches = np.concatenate((matches[chosen], matches[~chosen]))
    if matches.size == 0:
        return -1, f"no {human_name(CLASSES[class_id])} in reach"
    first_reason = ""
    for index in matches:
        reason = applies(int(index))
        if not reason:
            state.last_target = int(index)
            return int(index), ""
        first_reason = first_reason or reason
    return -1, first_reason


def _pickup(state: State, class_id: int) -> str:
    if state.held >= 0:
        return f"hands full: holding a {_name(state, state.held)}"

    def applies(index: int) -> str:
        return (
            ""
            if IS_MOVABLE[state.classes[index]]
            else f"a {_name(state, index)} cannot be picked up"
        )

    index, reason = resolve(state, class_id, applies)
    if index < 0:
        return reason
    state.parent[index] = -1
    state.held = index
    state.moved[index] = True
    state.moved[state.contents(index)] = True
    state.changed()
    return ""


def _put(state: State, class_id: int) -> str:
    held = state.held
    if held < 0:
        return "nothing in hand to put"

    def applies(index: int) -> str:
        if not IS_RECEPTACLE[state.classes[index]]:
            return f"a {_name(state, index)} is not a receptacle"
        if IS_OPENABLE[state.classes[index]] and not state.flags[index, OPEN]:
            return f"the {_name(state, index)} is closed"
        return ""

    receptacle, reason = resolve(state, class_id, applies)
    if receptacle < 0:
        return reason
    moving = [held, *state.contents(held)]
    delta = _place_point(state, receptacle) - state.positions[held]
    state.positions[moving] += delta
    state.parent[held] = receptacle
    state.held = -1
    if state.classes[receptacle] == _SINK_BASIN and _running_faucet(state, receptacle):
        _wash(state, moving)
    state.changed()
    return ""


def _place_point(state: State, receptacle: int) -> np.ndarray:
    """Where a put object lands: on a movable receptacle, its position; otherwise in front of
    the agent towards the receptacle, on the camera's line of sight (so it stays in reach)."""
    if IS_MOVABLE[state.classes[receptacle]]:
        return state.positions[receptacle].copy()
    ax, az = state.agent_xz
    fx, fz = FACING[state.rotation]
    rx, rz = state.positions[receptacle, 0] - ax, state.positions[receptacle, 2] - az
    angle = math.atan2(rx * fz - rz * fx, rx * fx + rz * fz)
    limit = math.radians(PUT_MAX_ANGLE)
    angle = min(max(angle, -limit), limit)
    low, high = PUT_DISTANCE
    distance = min(max(math.hypot(rx, rz), low), high)
    # rotate the facing vector by +angle (to the right): right vector is (fz, -fx)
    dx = fx * math.cos(angle) + fz * math.sin(angle)
    dz = fz * math.cos(angle) - fx * math.sin(angle)
    y = state.camera_y - distance * math.tan(math.radians(state.horizon))
    y = min(max(y, 0.0), state.camera_y + 0.3)
    return np.array([ax + distance * dx, y, az + distance * dz])


def _running_faucet(state: State, basin: int) -> bool:
    faucet = state.faucet_of.get(basin)
    return faucet is not None and bool(state.flags[faucet, ON])


def _wash(state: State, objects: list[int]) -> None:
    for index in objects:
        state.flags[index, CLEAN] = 1
        state.flags[index, DIRTY] = 0
        if int(state.classes[index]) in _FILLABLE:
            state.flags[index, FILLED] = 1


def _open(state: State, class_id: int) -> str:
    def applies(index: int) -> str:
        if not IS_OPENABLE[state.classes[index]]:
            return f"a {_name(state, index)} does not open"
        return f"the {_name(state, index)} is already open" if state.flags[index, OPEN] else ""

    index, reason = resolve(state, class_id, applies)
    if index < 0:
        return reason
    state.flags[index, OPEN] = 1
    if state.classes[index] == _MICROWAVE:
        state.flags[index, ON] = 0
    state.changed()
    return ""


def _close(state: State, class_id: int) -> str:
    def applies(index: int) -> str:
        if not IS_OPENABLE[state.classes[index]]:
            return f"a {_name(state, index)} does not close"
        return "" if state.flags[index, OPEN] else f"the {_name(state, index)} is already closed"

    index, reason = resolve(state, class_id, applies)
    if index < 0:
        return reason
    state.flags[index, OPEN] = 0
    if state.classes[index] == _FRIDGE:
        for inside in state.contents(index):
            state.flags[inside, COLD] = 1
    state.changed()
    return ""


def _toggle_on(state: State, class_id: int) -> str:
    def applies(index: int) -> str:
        if not IS_TOGGLEABLE[state.classes[index]]:
            return f"a {_name(state, index)} does not switch on"
        if state.flags[index, ON]:
            return f"the {_name(state, index)} is already on"
        if state.classes[index] == _MICROWAVE and state.flags[index, OPEN]:
            return "the microwave is open"
        return ""

    index, reason = resolve(state, class_id, applies)
    if index < 0:
        return reason
    state.flags[index, ON] = 1
    if state.classes[index] == _MICROWAVE:
        for inside in state.contents(index):
            state.flags[inside, HOT] = 1
    elif state.classes[index] == _FAUCET:
        for basin, faucet in state.faucet_of.items():
            if faucet == index:
                _wash(state, state.contents(basin))
    state.changed()
    return ""


def _toggle_off(state: State, class_id: int) -> str:
    def applies(index: int) -> str:
        if not IS_TOGGLEABLE[state.classes[index]]:
            return f"a {_name(state, index)} does not switch off"
        return "" if state.flags[index, ON] else f"the {_name(state, index)} is already off"

    index, reason = resolve(state, class_id, applies)
    if index < 0:
        return reason
    state.flags[index, ON] = 0
    state.changed()
    return ""


def _slice(state: State, class_id: int) -> str:
    if state.held < 0 or not IS_KNIFE[state.classes[state.held]]:
        return "slicing needs a knife or butter knife in hand"

    def applies(index: int) -> str:
        return "" if index in state.pieces else f"a {_name(state, index)} cannot be sliced"

    index, reason = resolve(state, class_id, applies)
    if index < 0:
        return reason
    pieces = list(state.pieces[index])
    state.active[index] = False
    state.active[pieces] = True
    state.positions[pieces] = state.positions[index]
    state.parent[pieces] = state.parent[index]
    state.flags[pieces] = state.flags[index]
    state.parent[index] = -1
    state.changed()
    return ""


_INTERACTIONS: dict[int, Callable[[State, int], str]] = {
    PICKUP: _pickup,
    PUT: _put,
    OPEN_OBJECT: _open,
    CLOSE_OBJECT: _close,
    TOGGLE_ON: _toggle_on,
    TOGGLE_OFF: _toggle_off,
    SLICE: _slice,
}
