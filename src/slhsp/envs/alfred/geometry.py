"""Units and geometry of the symbolic ALFRED world (measured on the ALFRED data).

Positions are metres (x, y, z) with y up; the agent stands on a 0.25 m grid (grid units are
integers: x = 0.25 * gx). Rotation index r: 0 faces +z, 1 faces +x, 2 faces -z, 3 faces -x
(yaw = 90 r degrees; RotateRight adds one). The camera pitch ``horizon`` is in degrees,
positive looking down, from -30 to 60 in steps of 15. The camera sits 0.675 m above the agent's
y. Horizontal angles are degrees, positive to the agent's right.
"""

from __future__ import annotations

import numpy as np

GRID = 0.25
"""Metres per grid step (one MoveAhead)."""
FACING: tuple[tuple[int, int], ...] = ((0, 1), (1, 0), (0, -1), (-1, 0))
"""Grid step (dx, dz) of a MoveAhead for each rotation index."""
HORIZON_MIN, HORIZON_MAX, HORIZON_STEP = -30, 60, 15
CAMERA_HEIGHT = 0.675
"""Camera height above the agent's y (metres)."""
FIELD_OF_VIEW = 60.0
"""Horizontal (and vertical) field of view in degrees."""


def to_grid(metres: float) -> int:
    """Grid index of a coordinate in metres."""
    return round(metres / GRID)


def rotation_index(yaw_degrees: float) -> int:
    """Rotation index (0..3) of a yaw in degrees."""
    return round(yaw_degrees / 90.0) % 4


def relative(
    agent_x: float, agent_z: float, rotation: int, camera_y: float, positions: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance (m, horizontal), horizontal angle (deg, + right) and downward angle (deg) of
    ``positions`` [N, 3] seen from an agent at (x, z) metres facing ``rotation``."""
    fx, fz = FACING[rotation]
    dx = positions[:, 0] - agent_x
    dz = positions[:, 2] - agent_z
    distance = np.hypot(dx, dz)
    # right vector of facing (fx, fz) is (fz, -fx) for this yaw convention
    angle = np.degrees(np.arctan2(dx * fz - dz * fx, dx * fx + dz * fz))
    down = np.degrees(np.arctan2(camera_y - positions[:, 1], distance))
    return distance, angle, down


def relative_from(
    agents_xz: np.ndarray, rotation: int, camera_y: float, position: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``relative`` of one ``position`` (x, y, z) seen from many agents [N, 2] (metres), all
    facing ``rotation``."""
    fx, fz = FACING[rotation]
    dx = position[0] - agents_xz[:, 0]
    dz = position[2] - agents_xz[:, 1]
    distance = np.hypot(dx, dz)
    angle = np.degrees(np.arctan2(dx * fz - dz * fx, dx * fx + dz * fz))
    down = np.degrees(np.arctan2(camera_y - position[1], distance))
    return distance, angle, down
