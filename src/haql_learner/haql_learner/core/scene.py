"""Scene geometry for visualisers: numpy arrays that become ``visualization_msgs/Marker`` fields (no ROS here).

The scene node (:mod:`haql_learner.nodes.scene_node`) turns these into a MarkerArray; the bag figure
(:mod:`haql_learner.core.scene_figure`) draws the same arrays with matplotlib, so the screenshot and a
visualiser show one geometry.

* :func:`cell_arrows`: one arrow per cell with a direction (the heuristic of ``haql_msgs/Heuristic``, the
  learned greedy policy of ``haql_msgs/GreedyPolicy``), from the cell centre along the direction;
* :func:`greedy_directions`: the direction the greedy policy ``argmax_a Q(s, a)`` drives from each cell;
* :func:`wall_cells`: centres of the occupied cells of an occupancy grid (one CUBE_LIST);
* :func:`sonar_cone`: the triangle fan of one sonar reading in ``base_link`` (one TRIANGLE_LIST);
* :func:`footprint`: the robot's rectangle in ``base_link`` (one LINE_STRIP).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from haql_core.robot import MacroAction

from .state import StateSpace

__all__ = [
    "Arrows",
    "NO_GREEDY",
    "cell_arrows",
    "footprint",
    "greedy_actions",
    "greedy_directions",
    "sonar_cone",
    "wall_cells",
]

NO_GREEDY = 255
"""``GreedyPolicy.greedy_action`` of a state whose actions all still have the same value (never updated)."""


@dataclass(frozen=True)
class Arrows:
    """Arrows of a per-cell direction field.

    Attributes:
        cells: int64[n] row-major cell index ``iy * cols + ix`` of each arrow (the marker id).
        start: float64[n, 2] arrow tails (cell centres), map frame, metres.
        end: float64[n, 2] arrow heads.
        direction: float64[n] the directions (radians, map frame).
    """

    cells: np.ndarray
    start: np.ndarray
    end: np.ndarray
    direction: np.ndarray


def cell_arrows(direction: np.ndarray, cell_size: float, origin: tuple[float, float], length: float = 0.7) -> Arrows:
    """Arrows of a ``(rows, cols)`` direction field (NaN = no arrow), ``length`` in cells."""
    d = np.asarray(direction, dtype=np.float64)
    rows, cols = d.shape
    cells = np.flatnonzero(np.isfinite(d.reshape(-1)))
    iy, ix = np.divmod(cells, cols)
    start = np.column_stack([origin[0] + (ix + 0.5) * cell_size, origin[1] + (iy + 0.5) * cell_size])
    ang = d.reshape(-1)[cells]
    half = 0.5 * length * cell_size
    vec = np.column_stack([np.cos(ang), np.sin(ang)]) * half
    return Arrows(cells.astype(np.int64), start - vec, start + vec, ang)


def greedy_actions(q: np.ndarray) -> np.ndarray:
    """uint8[n_states]: ``argmax_a Q(s, a)``, :data:`NO_GREEDY` where every action still has one value."""
    q = np.asarray(q, dtype=np.float64)
    out = np.argmax(q, axis=1).astype(np.uint8)
    out[np.all(q == q[:, :1], axis=1)] = NO_GREEDY
    return out


def greedy_directions(q: np.ndarray, space: StateSpace) -> np.ndarray:
    """float64[cells_y, cells_x]: the map-frame direction the greedy policy drives from each cell.

    Among the heading sectors of a cell whose greedy action translates (AHEAD: the sector's centre heading,
    BACK: the opposite one), the one with the highest ``max_a Q(s, a)``; NaN where no sector's greedy action
    translates (turns only, or never updated). One arrow per cell summarises a policy over (cell, heading).
    """
    c = space.config
    k = c.heading_sectors
    q = np.asarray(q, dtype=np.float64).reshape(c.cells_y * c.cells_x, k, -1)
    act = greedy_actions(q.reshape(-1, q.shape[-1])).reshape(-1, k)
    value = q.max(axis=2)
    centres = np.array([space.sector_centre(s) for s in range(k)])
    heading = np.where(act == int(MacroAction.BACK), centres[None, :] + math.pi, centres[None, :])
    drives = (act == int(MacroAction.AHEAD)) | (act == int(MacroAction.BACK))
    best = np.argmax(np.where(drives, value, -np.inf), axis=1)
    rows = np.arange(act.shape[0])
    out = np.arctan2(np.sin(heading[rows, best]), np.cos(heading[rows, best]))
    out[~drives.any(axis=1)] = np.nan
    return out.reshape(c.cells_y, c.cells_x)


def wall_cells(occupied: np.ndarray, resolution: float, origin: tuple[float, float]) -> np.ndarray:
    """float64[n, 2] centres of the occupied cells of a grid (row 0 at the lowest y, as OccupancyGrid)."""
    iy, ix = np.nonzero(np.asarray(occupied, dtype=bool))
    return np.column_stack([origin[0] + (ix + 0.5) * resolution, origin[1] + (iy + 0.5) * resolution])


def sonar_cone(x: float, y: float, angle: float, rng: float, cone_width: float, segments: int = 4) -> np.ndarray:
    """float64[segments, 3, 2]: triangles of one sonar cone in ``base_link`` (apex at the mount, radius ``rng``)."""
    a = angle + np.linspace(-0.5 * cone_width, 0.5 * cone_width, segments + 1)
    arc = np.column_stack([x + rng * np.cos(a), y + rng * np.sin(a)])
    apex = np.broadcast_to([x, y], (segments, 2))
    return np.stack([apex, arc[:-1], arc[1:]], axis=1)


def footprint(length: float, width: float) -> np.ndarray:
    """float64[6, 2]: closed outline of the robot body centred on ``base_link``, with a nose mark on +x."""
    hl, hw = 0.5 * length, 0.5 * width
    return np.array([[hl, 0.0], [hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw], [hl, 0.0]])
