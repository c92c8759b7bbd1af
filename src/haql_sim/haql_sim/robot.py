"""Pioneer 2DX geometry: body, wheels, sonar ring (ActivMedia P2DX manual; ARIA ``p2dx.p`` parameters).

All values are in the robot frame: origin on the floor below the midpoint of the wheel axle, x forward,
y left, angles anticlockwise from x.
"""

from __future__ import annotations

import math
from pathlib import Path

from haql_core.robot import SONAR_MOUNTS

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


def urdf_path() -> Path:
    """Return the path of the shipped Pioneer 2DX URDF."""
    return Path(__file__).resolve().parent / "urdf" / "pioneer2dx.urdf"
