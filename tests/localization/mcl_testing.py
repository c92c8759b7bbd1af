"""Test helpers for tests/localization: small synthetic maps and a ray-casting sonar, independent of haql_sim."""

from __future__ import annotations

import math

import numpy as np
from haql_core.occupancy_map import OccupancyMap
from haql_localization.core import SonarGeometry
from haql_localization.kernels import cast_rays_ref

RES = 0.05
MOUNTS = np.array(
    [
        [0.069, 0.136, math.radians(90)],
        [0.114, 0.119, math.radians(50)],
        [0.148, 0.078, math.radians(30)],
        [0.166, 0.027, math.radians(10)],
        [0.166, -0.027, math.radians(-10)],
        [0.148, -0.078, math.radians(-30)],
        [0.114, -0.119, math.radians(-50)],
        [0.069, -0.136, math.radians(-90)],
    ]
)
SONAR = SonarGeometry(MOUNTS, math.radians(15.0), 0.1, 3.0)


def rect_map(width: float, height: float, walls, res: float = RES) -> OccupancyMap:
    """Map with outer walls (one cell thick) and axis-aligned wall rectangles (x0, y0, x1, y1)."""
    rows, cols = int(round(height / res)), int(round(width / res))
    occ = np.zeros((rows, cols), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    xc = (np.arange(cols) + 0.5) * res
    yc = (np.arange(rows) + 0.5) * res
    for x0, y0, x1, y1 in walls:
        occ[np.ix_((yc > y0) & (yc < y1), (xc > x0) & (xc < x1))] = True
    return OccupancyMap(occupied=occ, unknown=np.zeros_like(occ), resolution=res)


def asymmetric_map() -> OccupancyMap:
    """A 4 m x 3 m room with an L-shaped wall and a pillar: no rotational or mirror symmetry."""
    return rect_map(4.0, 3.0, [(1.0, 0.0, 1.1, 1.2), (1.0, 1.1, 1.8, 1.2), (2.8, 1.9, 3.2, 2.3)])


def sonar_ranges(
    occ_map: OccupancyMap, pose, sonar: SonarGeometry = SONAR, rays: int = 3, noise: float = 0.0, rng=None
) -> np.ndarray:
    """Cone ranges: minimum over ``rays`` rays spread over each cone, from dense ray marching; optional noise."""
    x, y, th = pose
    out = np.empty(sonar.n_beams)
    offs = np.linspace(-0.5, 0.5, rays) * sonar.cone_width if rays > 1 else np.zeros(1)
    for k, (mx, my, a) in enumerate(sonar.mounts):
        sx = x + math.cos(th) * mx - math.sin(th) * my
        sy = y + math.sin(th) * mx + math.cos(th) * my
        r = cast_rays_ref(
            occ_map.occupied,
            occ_map.origin[0],
            occ_map.origin[1],
            occ_map.resolution,
            np.full(rays, sx),
            np.full(rays, sy),
            th + a + offs,
            sonar.max_range,
        )
        out[k] = r.min()
    if noise > 0:
        hit = out < sonar.max_range
        out[hit] = out[hit] + noise * rng.standard_normal(hit.sum())
    return np.clip(out, sonar.min_range, sonar.max_range)


def wrap(a: float) -> float:
    """Wrap to [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


def move(pose, trans: float, rot: float):
    """Drive ``trans`` along the heading, then turn ``rot``."""
    x, y, th = pose
    return (x + trans * math.cos(th), y + trans * math.sin(th), wrap(th + rot))
