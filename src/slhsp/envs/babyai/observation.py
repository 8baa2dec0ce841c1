"""The BabyAI observation as a categorical array, a short text description of the state, and the
observation in words for a grounded describer (``read_observation``).

Layout ([50, 3] uint8, one row per cell, columns = (object type, colour, state)):

- rows ``r * 7 + c`` for view row ``r`` (0 = farthest ahead, 6 = the agent's row) and view
  column ``c`` (0 = leftmost): minigrid's egocentric 7x7 view, whose cell under the agent
  (row 6, column 3, i.e. row 45) shows the carried object, if any;
- row 49: the agent itself in minigrid's full-grid encoding, (``agent`` = 10, red = 0, facing
  direction 0-3: east, south, west, north).

So column 0 takes minigrid's 11 object types, column 1 its 6 colours, column 2 the 3 door states
(open, closed, locked) or the agent's 4 directions.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from minigrid.core.constants import COLOR_TO_IDX, IDX_TO_COLOR, IDX_TO_OBJECT, OBJECT_TO_IDX
from minigrid.minigrid_env import MiniGridEnv

from slhsp.envs.base import ObservationSpec
from slhsp.envs.grounding import Observed

VIEW_SIZE = 7
AGENT_ROW = VIEW_SIZE * VIEW_SIZE
NUM_DIRECTIONS = 4
OBSERVATION_SPEC = ObservationSpec(
    kind="categorical",
    shape=(AGENT_ROW + 1, 3),
    dtype="uint8",
    vocab_sizes=(len(OBJECT_TO_IDX), len(COLOR_TO_IDX), NUM_DIRECTIONS),
)
DIRECTION_NAMES = ("east", "south", "west", "north")


def encode_observation(observation: Mapping[str, object]) -> np.ndarray:
    """Minigrid's observation (``image`` [7, 7, 3] indexed [x, y], ``direction``) -> [50, 3]."""
    image = np.asarray(observation["image"])
    if image.shape != (VIEW_SIZE, VIEW_SIZE, 3):
        raise ValueError(f"expected a {VIEW_SIZE}x{VIEW_SIZE} view, got image {image.shape}")
    encoded = np.empty(OBSERVATION_SPEC.shape, dtype=np.uint8)
    encoded[:AGENT_ROW] = image.transpose(1, 0, 2).reshape(AGENT_ROW, 3)
    encoded[AGENT_ROW] = (
        OBJECT_TO_IDX["agent"],
        COLOR_TO_IDX["red"],
        int(observation["direction"]),
    )
    return encoded


CARRIED_ROW = (VIEW_SIZE - 1) * VIEW_SIZE + VIEW_SIZE // 2
"""The view cell under the agent: it shows the carried object."""
OBJECT_WORDS = frozenset({"key", "ball", "box", "door"})


def read_observation(observation: np.ndarray) -> Observed:
    """The objects in view ("red ball", "blue door"), the carried one; BabyAI reports no failed
    action, so none is."""
    rows = np.asarray(observation)

    def word(row: np.ndarray) -> str | None:
        kind = IDX_TO_OBJECT[int(row[0])]
        return f"{IDX_TO_COLOR[int(row[1])]} {kind}" if kind in OBJECT_WORDS else None

    seen = [word(rows[i]) for i in range(AGENT_ROW) if i != CARRIED_ROW]
    return Observed(
        tuple(dict.fromkeys(w for w in seen if w)), word(rows[CARRIED_ROW]), failed=False
    )


def describe_state(env: MiniGridEnv) -> str:
    """One line for people: position, heading, what is in front and what is carried."""
    front = env.grid.get(*env.front_pos)
    carrying = env.carrying
    x, y = (int(v) for v in env.agent_pos)
    return (
        f"at ({x}, {y}) facing {DIRECTION_NAMES[env.agent_dir]}; "
        f"in front: {_object_text(front)}; carrying: {_object_text(carrying)}"
    )


def _object_text(obj: object) -> str:
    if obj is None:
        return "nothing"
    text = f"{obj.color} {obj.type}"  # type: ignore[attr-defined]
    if obj.type == "door":  # type: ignore[attr-defined]
        text += " (locked)" if obj.is_locked else " (open)" if obj.is_open else " (closed)"  # type: ignore[attr-defined]
    return text
