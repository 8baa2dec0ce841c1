"""The symbolic ALFRED observation in words, for a grounded describer
(``EnvSpec.read_observation``): each seen object by its human name (the names of the plan's
"Go to the X" templates), a movable one with the receptacle it is in or on; what the agent
holds; whether the last action failed. Layout of the observation: :mod:`slhsp.envs.alfred.view`.
"""

from __future__ import annotations

import numpy as np

from slhsp.envs.alfred.objects import CLASSES, IS_MOVABLE, human_name
from slhsp.envs.grounding import Observed

CLASS, RECEPTACLE, FAILED = 0, 12, 13
"""Columns: class id + 1, receptacle class id + 1, last action failed (agent row)."""


def read_observation(observation: np.ndarray) -> Observed:
    """The words of one [32, 14] observation (rows in the view's order: in reach, then nearest)."""
    rows = np.asarray(observation)
    held = int(rows[0, CLASS]) - 1
    words = []
    for row in rows[1:]:
        kind = int(row[CLASS]) - 1
        if kind < 0:
            continue
        name = human_name(CLASSES[kind])
        receptacle = int(row[RECEPTACLE]) - 1
        if IS_MOVABLE[kind] and receptacle >= 0:
            name = f"{name} on {human_name(CLASSES[receptacle])}"
        words.append(name)
    return Observed(
        objects=tuple(dict.fromkeys(words)),
        holding=human_name(CLASSES[held]) if held >= 0 else None,
        failed=bool(rows[0, FAILED]),
    )
