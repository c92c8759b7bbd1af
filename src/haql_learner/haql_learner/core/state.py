"""Discrete state of the robot experiment and its goal region (Bianchi et al. (2008), Sec. 6.3).

The learner sees the localization estimate ``(x, y, theta)`` only through a coarse grid: 20 x 20 cells of
0.5 m ("approximately the diameter of the robot") and 16 heading sectors, 6,400 states in all.

Heading sectors versus turn angle
---------------------------------
The paper says the orientation "was partitioned in 16 discrete values, each corresponding to a 0.35
radians sector" and the turn actions rotate by 0.35 rad, but 16 sectors cover ``2*pi/16 = 0.3927`` rad each
(16 x 0.35 = 5.6 rad < 2*pi). Both numbers are kept as parameters (:attr:`StateSpaceConfig.heading_sectors`,
and the simulator's turn angle) with the paper's values as defaults. Consequence: one turn (0.35 rad) is
*shorter* than one sector (0.393 rad), so a single turn usually, but not always, changes the sector: from a
heading in the first 0.043 rad of a sector a turn stays in the same sector, and after 9 turns the heading has
drifted by about a third of a sector relative to the sector centres. A policy therefore sometimes needs an
extra turn to reach a sector, and the same state/action pair is slightly stochastic even with perfect
localization. The defaults centre the sectors on the four cardinal directions
(``sector_offset = -pi/16``, sector 0 = ``[-pi/16, pi/16)``): "ahead" from a cardinal sector then moves
straight into the next grid cell, which halved HAQL's episode lengths in the idealized model (issue 7).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from haql_core.params import Param
from haql_core.robot import CELL_SIZE, GOAL_REGION, wrap_angle

__all__ = [
    "GEOMETRY_PARAMETERS",
    "GoalRegion",
    "StateSpace",
    "StateSpaceConfig",
    "geometry_from_values",
    "geometry_parameters",
]


@dataclass(frozen=True)
class StateSpaceConfig:
    """Discretization of ``(x, y, theta)``; defaults are Bianchi et al. (2008), Sec. 6.3.

    Attributes:
        cells_x: number of cells along x (20 in the paper).
        cells_y: number of cells along y (20 in the paper).
        cell_size: cell edge in metres (0.5 m, "approximately the diameter of the robot").
        origin_x: x of the lower-left corner of cell (0, 0), metres.
        origin_y: y of the lower-left corner of cell (0, 0), metres.
        heading_sectors: number of heading sectors (16 in the paper).
        sector_offset: start angle of sector 0, radians. ``None`` means ``-pi/heading_sectors``: sectors
            centred on 0, pi/2, pi, -pi/2 (the cardinal directions). ``0.0`` starts sector 0 at 0 rad.
    """

    cells_x: int = 20
    cells_y: int = 20
    cell_size: float = CELL_SIZE
    origin_x: float = 0.0
    origin_y: float = 0.0
    heading_sectors: int = 16
    sector_offset: float | None = None

    def __post_init__(self):
        if self.cells_x < 1 or self.cells_y < 1:
            raise ValueError(f"cells_x and cells_y must be >= 1, got {self.cells_x}, {self.cells_y}")
        if not self.cell_size > 0.0:
            raise ValueError(f"cell_size must be > 0, got {self.cell_size}")
        if self.heading_sectors < 4 or self.heading_sectors % 4 != 0:
            raise ValueError(f"heading_sectors must be a positive multiple of 4, got {self.heading_sectors}")


class StateSpace:
    """Maps continuous poses to discrete states ``index = (iy * cells_x + ix) * sectors + k``.

    Cells are indexed ``(ix, iy)``: ``ix`` along x, ``iy`` along y; a cell index is ``iy * cells_x + ix``
    (row-major with rows along y, as ``haql_msgs/Heuristic`` and ``nav_msgs/OccupancyGrid``). Poses
    outside the grid are clamped into the border cells (the localization estimate can wander slightly
    outside the arena).
    """

    def __init__(self, config: StateSpaceConfig | None = None):
        """Build the state space from ``config`` (paper defaults when None)."""
        self.config = config or StateSpaceConfig()
        c = self.config
        self.sector_width = 2.0 * math.pi / c.heading_sectors
        self.sector_offset = -self.sector_width / 2.0 if c.sector_offset is None else float(c.sector_offset)
        self.n_cells = c.cells_x * c.cells_y
        self.n_states = self.n_cells * c.heading_sectors

    # ----------------------------------------------------------------- cells
    def cell_xy(self, x: float, y: float) -> tuple[int, int]:
        """Cell ``(ix, iy)`` containing the point (clamped to the grid)."""
        c = self.config
        ix = int(math.floor((x - c.origin_x) / c.cell_size))
        iy = int(math.floor((y - c.origin_y) / c.cell_size))
        return min(max(ix, 0), c.cells_x - 1), min(max(iy, 0), c.cells_y - 1)

    def cell_index(self, x: float, y: float) -> int:
        """Row-major cell index ``iy * cells_x + ix`` of the point."""
        ix, iy = self.cell_xy(x, y)
        return iy * self.config.cells_x + ix

    def cell_centre(self, cell: int) -> tuple[float, float]:
        """Centre ``(x, y)`` in metres of a cell index."""
        c = self.config
        iy, ix = divmod(int(cell), c.cells_x)
        return c.origin_x + (ix + 0.5) * c.cell_size, c.origin_y + (iy + 0.5) * c.cell_size

    # --------------------------------------------------------------- heading
    def sector(self, theta: float) -> int:
        """Heading sector of an angle (any real, radians)."""
        k = int(math.floor(((theta - self.sector_offset) % (2.0 * math.pi)) / self.sector_width))
        return k % self.config.heading_sectors

    def sector_centre(self, k: int) -> float:
        """Centre angle of sector ``k``, wrapped to ``(-pi, pi]`` (:func:`haql_core.robot.wrap_angle`)."""
        return float(wrap_angle(self.sector_offset + (k + 0.5) * self.sector_width))

    # ----------------------------------------------------------------- state
    def state(self, x: float, y: float, theta: float) -> int:
        """Discrete state index of a pose."""
        return self.cell_index(x, y) * self.config.heading_sectors + self.sector(theta)

    def decode(self, state: int) -> tuple[int, int]:
        """``(cell_index, sector)`` of a state index."""
        cell, k = divmod(int(state), self.config.heading_sectors)
        return cell, k


@dataclass(frozen=True)
class GoalRegion:
    """Axis-aligned goal region, closed on all sides (Bianchi et al. (2008), Sec. 6.3).

    Attributes:
        x_min: metres (9.25 in the paper: "9250mm <= x, y <= 9750mm").
        x_max: metres (9.75).
        y_min: metres (9.25).
        y_max: metres (9.75).
    """

    x_min: float = GOAL_REGION[0]
    x_max: float = GOAL_REGION[1]
    y_min: float = GOAL_REGION[2]
    y_max: float = GOAL_REGION[3]

    def __post_init__(self):
        if not (self.x_min <= self.x_max and self.y_min <= self.y_max):
            raise ValueError(f"empty goal region {self}")

    def contains(self, x: float, y: float) -> bool:
        """True when the point lies in the region (borders included)."""
        return self.x_min <= x <= self.x_max and self.y_min <= y <= self.y_max

    def cells(self, space: StateSpace) -> list[int]:
        """Every cell index whose area meets the region (the region may straddle cells).

        Heuristic Backpropagation must start from all of them (issue 7: seeding from one corner cell
        left the heuristic empty when the robot never entered that cell).
        """
        c = space.config
        out = []
        for iy in range(c.cells_y):
            y0 = c.origin_y + iy * c.cell_size
            y1 = y0 + c.cell_size
            if y1 <= self.y_min or y0 > self.y_max:
                continue
            for ix in range(c.cells_x):
                x0 = c.origin_x + ix * c.cell_size
                x1 = x0 + c.cell_size
                if x1 <= self.x_min or x0 > self.x_max:
                    continue
                out.append(iy * c.cells_x + ix)
        return out


GEOMETRY_PARAMETERS = {
    "cells_x": Param(20, "StateSpaceConfig.cells_x: cells along x", 1, 10_000),
    "cells_y": Param(20, "StateSpaceConfig.cells_y: cells along y", 1, 10_000),
    "cell_size": Param(CELL_SIZE, "StateSpaceConfig.cell_size: cell edge (m)", 0.0, 100.0, lo_open=True),
    "heading_sectors": Param(16, "StateSpaceConfig.heading_sectors: heading sectors", 4, 1024),
    "goal_x_min": Param(GOAL_REGION[0], "GoalRegion.x_min (m)", -1e6, 1e6),
    "goal_x_max": Param(GOAL_REGION[1], "GoalRegion.x_max (m)", -1e6, 1e6),
    "goal_y_min": Param(GOAL_REGION[2], "GoalRegion.y_min (m)", -1e6, 1e6),
    "goal_y_max": Param(GOAL_REGION[3], "GoalRegion.y_max (m)", -1e6, 1e6),
}
"""ROS parameters of the state grid and goal region shared by the learner and heuristic nodes (paper defaults)."""


def geometry_parameters() -> dict:
    """:data:`GEOMETRY_PARAMETERS` (a :class:`haql_core.params.Param` table; goal bounds finite), as a new dict."""
    return dict(GEOMETRY_PARAMETERS)


def geometry_from_values(v: dict) -> tuple[StateSpace, GoalRegion]:
    """State space and goal region from :data:`GEOMETRY_PARAMETERS` values."""
    space = StateSpace(
        StateSpaceConfig(
            cells_x=int(v["cells_x"]),
            cells_y=int(v["cells_y"]),
            cell_size=float(v["cell_size"]),
            heading_sectors=int(v["heading_sectors"]),
        )
    )
    goal = GoalRegion(float(v["goal_x_min"]), float(v["goal_x_max"]), float(v["goal_y_min"]), float(v["goal_y_max"]))
    return space, goal
