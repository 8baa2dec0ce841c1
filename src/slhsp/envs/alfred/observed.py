"""The symbolic ALFRED observation read for the agent: the classes it shows
(``EnvSpec.seen_arguments``), the movements it shows can succeed
(``EnvSpec.possible_actions``), and in words, for a grounded describer
(``EnvSpec.read_observation``): each seen movable object by its human name with the receptacle
it is in or on (the names of the plan's "Go to the X" templates); what the agent holds; whether
the last action failed. Furniture and appliances are left out: where a movable lies names its
receptacle, and the appliances a task needs follow from the goal, while listing every one seen
would triple the describer's input. Layout of the observation: :mod:`slhsp.envs.alfred.view`.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from slhsp.envs.alfred.actions import ACTIONS, LOOK_DOWN, LOOK_UP, MOVE_AHEAD
from slhsp.envs.alfred.geometry import HORIZON_MAX, HORIZON_MIN, HORIZON_STEP
from slhsp.envs.alfred.mentions import mentioned_class_ids
from slhsp.envs.alfred.objects import CLASSES, IS_MOVABLE, IS_OPENABLE, NUM_CLASSES, human_name
from slhsp.envs.grounding import Observed

CLASS, OPEN, RECEPTACLE, FAILED, IN_REACH = 0, 4, 12, 13, 13
"""Columns: class id + 1, open flag, receptacle class id + 1, last action failed (agent row),
in reach (object rows)."""
PITCH, FREE_AHEAD = 1, 2
"""Agent-row columns: camera pitch bin, free cells straight ahead."""
LOWEST_PITCH = (HORIZON_MAX - HORIZON_MIN) // HORIZON_STEP


def read_observation(observation: np.ndarray) -> Observed:
    """The words of one [32, 14] observation (rows in the view's order: in reach, then nearest)."""
    rows = np.asarray(observation)
    held = int(rows[0, CLASS]) - 1
    words = []
    for row in rows[1:]:
        kind = int(row[CLASS]) - 1
        if kind < 0:
            continue
        if not IS_MOVABLE[kind]:
            continue
        name = human_name(CLASSES[kind])
        receptacle = int(row[RECEPTACLE]) - 1
        words.append(f"{name} on {human_name(CLASSES[receptacle])}" if receptacle >= 0 else name)
    return Observed(
        objects=tuple(dict.fromkeys(words)),
        holding=human_name(CLASSES[held]) if held >= 0 else None,
        failed=bool(rows[0, FAILED]),
    )


def possible_actions(observations: Tensor) -> Tensor:
    """The actions each observation [B, 32, 14] shows can succeed: bool [B, actions]. A
    MoveAhead needs free floor straight ahead, a LookUp or LookDown room to pitch the camera
    (within [-30, 60] degrees); the other actions are not ruled out (an interaction's success
    depends on its object)."""
    agent = observations[:, 0]
    possible = torch.ones(agent.shape[0], len(ACTIONS), dtype=torch.bool, device=agent.device)
    possible[:, MOVE_AHEAD] = agent[:, FREE_AHEAD] > 0
    possible[:, LOOK_UP] = agent[:, PITCH] > 0
    possible[:, LOOK_DOWN] = agent[:, PITCH] < LOWEST_PITCH
    return possible


def seen_arguments(observations: Tensor) -> Tensor:
    """The classes each observation [B, 32, 14] shows (its object rows): bool [B, classes]."""
    classes = observations[:, 1:, CLASS].long()  # class id + 1, 0 = an empty row
    seen = torch.zeros(classes.shape[0], NUM_CLASSES + 1, dtype=torch.bool, device=classes.device)
    seen.scatter_(1, classes, True)
    return seen[:, 1:]


def shows_in_reach(observation: np.ndarray, instruction: str, following: str) -> bool | None:
    """Whether the [32, 14] observation shows in reach an object of the class ``following``
    acts on: the first class it names that the agent does not hold ("Pick up the clock from
    the desk": a clock; "Put the clock on the desk", the clock held: a desk; each meaning of an
    ambiguous word). None where it cannot tell: ``instruction`` is no "Go to", or ``following``
    names no class."""
    if not instruction.strip().lower().startswith("go to"):
        return None
    rows = np.asarray(observation)
    held = int(rows[0, CLASS]) - 1
    in_reach = {int(row[CLASS]) - 1 for row in rows[1:] if row[CLASS] and row[IN_REACH]}
    for classes in mentioned_class_ids(following):
        if classes and held not in classes:
            return bool(classes & in_reach)
    return None


def hides_in_reach(observation: np.ndarray) -> bool:
    """Whether the [32, 14] observation shows in reach a closed container (a fridge, a drawer,
    ...), which may hold unseen what the next step acts on."""
    rows = np.asarray(observation)[1:]
    return any(
        row[CLASS] and row[IN_REACH] and IS_OPENABLE[int(row[CLASS]) - 1] and not row[OPEN]
        for row in rows
    )
