"""Pioneer 2DX geometry: body, wheels, sonar ring (ActivMedia P2DX manual; ARIA ``p2dx.p`` parameters).

All values are in the robot frame: origin on the floor below the midpoint of the wheel axle, x forward,
y left, angles anticlockwise from x.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = [
    "BODY_HEIGHT",
    "BODY_LENGTH",
    "BODY_WIDTH",
    "CIRCUMSCRIBED_RADIUS",
    "SONAR_HEIGHT",
    "SONAR_MOUNTS",
    "WHEEL_RADIUS",
    "WHEEL_SEPARATION",
    "urdf_path",
]

BODY_LENGTH = 0.445
"""Body length along x (m)."""
BODY_WIDTH = 0.38
"""Body width along y including the wheels (m)."""
BODY_HEIGHT = 0.19
"""Height of the body box (m); it spans z = 0.04 .. 0.23 m."""
WHEEL_RADIUS = 0.0825
"""Drive-wheel radius (m)."""
WHEEL_SEPARATION = 0.33
"""Distance between the drive-wheel contact points (m)."""
CASTER_X = -0.19
"""x of the rear caster (m); its sphere (r = 0.025 m) lies inside the body footprint."""
CIRCUMSCRIBED_RADIUS = math.hypot(BODY_LENGTH / 2, BODY_WIDTH / 2)
"""Radius of the circle around the axle midpoint that contains the whole footprint (m)."""
SONAR_HEIGHT = 0.2
"""Height of the sonar ring above the floor (m)."""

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
"""float64[8, 3]: (x, y, beam angle) of the 8 front sonars, ordered left (+90 deg) to right (-90 deg), as in ARIA."""
SONAR_MOUNTS.setflags(write=False)


def urdf_path() -> Path:
    """Return the path of the shipped Pioneer 2DX URDF."""
    return Path(__file__).resolve().parent / "urdf" / "pioneer2dx.urdf"
