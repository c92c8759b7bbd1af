"""Robot primitives of the robot experiment, defined once for every package (Bianchi et al. (2008), Sec. 6.3).

ROS-free and numba-free: the macro-action enum with its motion signs, :class:`Pose2D`, the one angle-wrap
convention, yaw <-> quaternion, the Pioneer 2DX sonar mounts and the paper's arena constants (room, cell, goal region).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

__all__ = [
    "ARENA_SIZE",
    "CELL_SIZE",
    "GOAL_REGION",
    "SONAR_MOUNTS",
    "MacroAction",
    "Pose2D",
    "quaternion_to_yaw",
    "wrap_angle",
    "yaw_to_quaternion",
]


class MacroAction(IntEnum):
    """The paper's four macro-actions (Sec. 6.3); values equal the ``haql_msgs/srv/ExecuteAction`` codes."""

    AHEAD = 0
    """Move ahead by ``step_distance`` (one robot diameter)."""
    BACK = 1
    """Move backwards by ``step_distance``."""
    TURN_LEFT = 2
    """Turn anticlockwise by ``turn_angle``."""
    TURN_RIGHT = 3
    """Turn clockwise by ``turn_angle``."""

    @property
    def translation(self) -> int:
        """Sign of the translation: +1 AHEAD, -1 BACK, 0 for a turn."""
        return _TRANSLATION[self]

    @property
    def rotation(self) -> int:
        """Sign of the rotation: +1 TURN_LEFT (anticlockwise), -1 TURN_RIGHT, 0 for a translation."""
        return _ROTATION[self]


_TRANSLATION = (1, -1, 0, 0)
_ROTATION = (0, 0, 1, -1)


@dataclass(frozen=True)
class Pose2D:
    """A planar pose in the map frame: metres, radians in (-pi, pi]."""

    x: float
    y: float
    theta: float

    def as_array(self) -> np.ndarray:
        """Return ``[x, y, theta]`` as float64."""
        return np.array([self.x, self.y, self.theta], dtype=np.float64)


def wrap_angle(a):
    """Wrap an angle (radians; a float or an array) to (-pi, pi], as ROS ``angles::normalize_angle``.

    A float gives a float, anything else a float64 array. Equal, bit for bit, to ``(a + pi) % (2 pi) - pi``
    except where ``a + pi`` is a multiple of ``2 pi``: there this gives ``pi`` and that ``-pi``.
    """
    if isinstance(a, float | int):
        a = math.fmod(a + math.pi, 2.0 * math.pi)
        if a <= 0.0:
            a += 2.0 * math.pi
        return a - math.pi
    a = np.fmod(np.asarray(a, dtype=np.float64) + math.pi, 2.0 * math.pi)
    return np.where(a <= 0.0, a + 2.0 * math.pi, a) - math.pi


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Unit quaternion ``(x, y, z, w)`` of a rotation by ``yaw`` about z."""
    return 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rotation about z, radians in [-pi, pi]) of a unit quaternion (the ROS ``tf2::getYaw`` formula)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


SONAR_MOUNTS = np.array(
    [
        [0.069, 0.136, math.radians(90.0)],
        [0.114, 0.119, math.radians(50.0)],
        [0.148, 0.078, math.radians(30.0)],
        [0.166, 0.027, math.radians(10.0)],
        [0.166, -0.027, math.radians(-10.0)],
        [0.148, -0.078, math.radians(-30.0)],
        [0.114, -0.119, math.radians(-50.0)],
        [0.069, -0.136, math.radians(-90.0)],
    ],
    dtype=np.float64,
)
"""float64[8, 3]: (x, y, beam angle) of the Pioneer 2DX's 8 front sonars in base_link (m, rad), ordered left
(+90 deg) to right (-90 deg), as in ARIA ``p2dx.p``."""
SONAR_MOUNTS.setflags(write=False)

ARENA_SIZE = 10.0
"""Side of the paper's square room (m), Sec. 6.3."""

CELL_SIZE = 0.5
"""Edge of a learning-grid cell (m): "approximately the diameter of the robot", Sec. 6.3."""

GOAL_REGION = (9.25, 9.75, 9.25, 9.75)
"""Goal region ``(x_min, x_max, y_min, y_max)`` (m): "9250mm <= x, y <= 9750mm", Sec. 6.3."""
