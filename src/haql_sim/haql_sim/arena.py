"""The default arena: the paper's 10 m x 10 m room with interior walls (Bianchi et al. (2008), Sec. 6.3).

The paper only shows its Saphira environment in Fig. 19; this arena is designed in that spirit:

* a 10 m x 10 m square (origin ``[0, 0, 0]``, 0.05 m pixels, 200 x 200 image) with 0.1 m outer walls;
* interior walls and two pillars so that the straight path from the lower-left to the upper-right corner is
  blocked and navigation is not trivial, with every passage at least 0.9 m wide (a P2DX is 0.445 x 0.38 m
  and needs 0.59 m to turn in place, so it can turn in every passage);
* the goal region ``9.25 <= x, y <= 9.75`` m (upper right) is wall-free with more than 1.5 m of clearance;
* no rotational or mirror symmetry, so global localization from sonar is not ambiguous.

Wall rectangles are aligned to the 0.5 m learning grid of Sec. 6.3 (20 x 20 cells) or to its half-cells.
The shipped ``maps/arena.yaml`` + ``maps/arena.pgm`` are written by :func:`write_default_arena` (run
``python -m haql_sim.arena``) and a test checks that they match :func:`default_arena_walls`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from haql_core.occupancy_map import OccupancyMap, load_map
from haql_core.robot import ARENA_SIZE, GOAL_REGION

__all__ = [
    "ARENA_RESOLUTION",
    "ARENA_SIZE",
    "GOAL_REGION",
    "default_arena_walls",
    "default_map_path",
    "load_default_map",
    "rasterize_walls",
    "write_default_arena",
]

ARENA_RESOLUTION = 0.05
"""Metres per pixel of the shipped map."""

_OUTER_WALL = 0.1


def default_arena_walls() -> list[tuple[float, float, float, float]]:
    """Return the arena's wall rectangles ``(x_min, y_min, x_max, y_max)`` in metres (outer walls first)."""
    s, w = ARENA_SIZE, _OUTER_WALL
    outer = [(0.0, 0.0, s, w), (0.0, s - w, s, s), (0.0, 0.0, w, s), (s - w, 0.0, s, s)]
    interior = [
        (0.0, 3.0, 4.0, 3.1),  # long wall from the west wall, a third of the way up
        (6.0, 1.5, 6.1, 5.5),  # free-standing north-south wall in the lower right
        (1.5, 6.5, 5.0, 6.6),  # east-west wall in the upper left ...
        (3.5, 6.6, 3.6, 8.5),  # ... with a stub to the north (a T)
        (7.5, 6.5, 8.5, 7.5),  # 1 m pillar south-west of the goal
        (8.0, 2.5, 9.0, 3.0),  # 1 m x 0.5 m block near the east wall
    ]
    return outer + interior


def rasterize_walls(
    walls: list[tuple[float, float, float, float]], size: float = ARENA_SIZE, resolution: float = ARENA_RESOLUTION
) -> OccupancyMap:
    """Rasterize axis-aligned wall rectangles into an :class:`OccupancyMap` (cells whose centre is inside)."""
    n = round(size / resolution)
    occupied = np.zeros((n, n), dtype=bool)
    centres = (np.arange(n) + 0.5) * resolution
    for x0, y0, x1, y1 in walls:
        cols = (centres > x0) & (centres < x1)
        rows = (centres > y0) & (centres < y1)
        occupied[np.ix_(rows, cols)] = True
    return OccupancyMap(occupied=occupied, unknown=np.zeros_like(occupied), resolution=resolution)


def default_map_path() -> Path:
    """Return the path of the shipped default arena yaml (``haql_sim/maps/arena.yaml``)."""
    return Path(__file__).resolve().parent / "maps" / "arena.yaml"


def load_default_map() -> OccupancyMap:
    """Load the shipped default arena."""
    return load_map(default_map_path())


def write_default_arena(yaml_path: str | Path | None = None) -> Path:
    """Write the default arena as map_server files (default: the package's ``maps/arena.yaml``)."""
    path = Path(yaml_path) if yaml_path is not None else default_map_path()
    path.parent.mkdir(parents=True, exist_ok=True)
    rasterize_walls(default_arena_walls()).save(path)
    return path


if __name__ == "__main__":  # pragma: no cover - maintenance command
    print(write_default_arena())
