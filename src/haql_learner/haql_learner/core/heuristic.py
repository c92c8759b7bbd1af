"""The robot heuristic pi^H over (x, y, theta): Heuristics from Exploration for Sec. 6.3.

Built in two stages (Bianchi et al. (2008), Sec. 4 and 6.3, Figs 21-22):

1. **Structure from Exploration** (:mod:`haql_learner.core.structure`): thresholded visit counts (the sketch)
   and the observed cell-to-cell moves between sketch cells.
2. **Heuristic Backpropagation** (Sec. 4.2) over that move graph, started from *every* cell that meets the
   goal region (iteration 0); each newly reached cell gets the direction (map frame) of the already-defined
   neighbour it was reached from. Goal cells point at the centre of the goal region.

Two versions of stage 2 (``connectivity``):

* ``4`` -- the paper's: the four side neighbours, one step each (breadth-first backpropagation); routes are
  staircases of 90-degree turns.
* ``8`` (default) -- a generalisation for the robot: the diagonal neighbours too, each allowed only where both
  side cells are passable (:func:`~haql_learner.core.structure.diagonal_passable`, no wall corner is cut), at cost
  sqrt(2) against 1 for a side move (Dijkstra, :func:`haql_core.heuristic.heuristic_backpropagation_weighted`).

Ties between equally short routes (``tie_break``): ``order`` keeps the first direction in E, N, W, S (then NE,
NW, SW, SE) order, as the paper keeps one of the equally good actions; ``wall`` (default) prefers the neighbour
with the fewest bump records of Structure from Exploration, so that routes keep off the walls the robot bumped
into (issue 12: with ``order`` the heuristic hugged walls and the robot got pinned there).

Rule for pi^H(s), s = (cell, heading sector k):
    let d be the backpropagated direction of the cell and phi_k the centre of sector k;
    if d lies inside sector k (``|wrap(d - phi_k)| < sector_width / 2``) -> AHEAD;
    else turn towards d the short way: ``0 < wrap(d - phi_k) < pi`` -> TURN_LEFT, otherwise TURN_RIGHT
    (so exactly opposite turns right);
    no heuristic (-1) where the cell has no direction. BACK is never the heuristic action. With 16 sectors
    centred on the cardinal directions, the diagonal directions (odd multiples of pi/4) are sector centres too.

The heuristic values then follow Eq. (12) with a margin eta (:func:`heuristic_values`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from haql_core.heuristic import heuristic_backpropagation, heuristic_backpropagation_weighted
from haql_core.robot import MacroAction, wrap_angle

from .state import GoalRegion, StateSpace
from .structure import (
    DIAGONAL_ANGLES,
    DIAGONAL_OFFSETS,
    DIRECTION_ANGLES,
    DIRECTION_OFFSETS,
    StructureFromExploration,
    diagonal_passable,
)

__all__ = [
    "CONNECTIVITIES",
    "NO_ACTION",
    "TIE_BREAKS",
    "RobotHeuristic",
    "build_robot_heuristic",
    "heuristic_backpropagation_cells",
    "heuristic_backpropagation_cells_weighted",
]

CONNECTIVITIES = (4, 8)
"""Neighbourhoods of Heuristic Backpropagation over the cells (module docstring)."""

TIE_BREAKS = ("order", "wall")
"""Tie-breaking rules between equally short routes (module docstring)."""

MOVE_ANGLES = DIRECTION_ANGLES + DIAGONAL_ANGLES
"""Map-frame angle of the 8 cell moves: E, N, W, S, NE, NW, SW, SE."""

NO_ACTION = -1
"""pi^H(s) where no heuristic is defined."""


def heuristic_backpropagation_cells(passable: np.ndarray, goal_cells: list[int], cells_x: int):
    """Heuristic Backpropagation (Bianchi et al. (2008), Sec. 4.2) over a 4-connected passability graph.

    A thin adapter to :func:`haql_core.heuristic.heuristic_backpropagation`: the graph becomes a
    ``known_next_state`` table over cells with the four move directions as actions (a blocked direction
    stays in place), propagated from all goal cells at once. Ties keep the first direction in E, N, W, S
    order, so the result is deterministic.

    Args:
        passable: bool[cells_y, cells_x, 4], symmetric edges (see ``StructureFromExploration.passable``).
        goal_cells: row-major cell indices to start from.
        cells_x: number of columns.

    Returns:
        ``(direction_index, iteration)``: int arrays [cells_y, cells_x]; direction index into
        ``DIRECTION_OFFSETS`` (-1 for goal cells and unreached cells), iteration (0 = goal, -1 unreached).
    """
    ny, nx = passable.shape[:2]
    n = ny * nx
    cells = np.arange(n)
    iy, ix = np.divmod(cells, cells_x)
    next_state = np.repeat(cells[:, None], 4, axis=1)
    for d, (dx, dy) in enumerate(DIRECTION_OFFSETS):
        ok = passable.reshape(n, 4)[:, d]
        next_state[ok, d] = ((iy + dy) * cells_x + (ix + dx))[ok]
    known = passable.reshape(n, 4).any(axis=1)
    hp = heuristic_backpropagation(next_state, np.asarray(sorted({int(c) for c in goal_cells})), known=known)
    return (hp.policy.astype(np.int64).reshape(ny, nx), hp.iteration.astype(np.int64).reshape(ny, nx))


def heuristic_backpropagation_cells_weighted(
    passable: np.ndarray, goal_cells: list[int], cells_x: int, connectivity: int = 8, tie_key: np.ndarray | None = None
):
    """Cost-weighted Heuristic Backpropagation over the cells (Sec. 4.2; module docstring).

    Args:
        passable: bool[cells_y, cells_x, 4] symmetric side edges (see ``StructureFromExploration.passable``).
        goal_cells: row-major cell indices to start from.
        cells_x: number of columns.
        connectivity: 8 adds the diagonals of :func:`~haql_learner.core.structure.diagonal_passable` (cost sqrt(2));
            4 uses the side moves only.
        tie_key: optional float[cells_y, cells_x]; among equally short routes the next cell with the smallest key
            wins, then the first move in E, N, W, S, NE, NW, SW, SE order.

    Returns:
        ``(move_index, iteration)``: int arrays [cells_y, cells_x]; move index into E, N, W, S, NE, NW, SW, SE
        (-1 for goal cells and unreached cells), iteration = moves to a goal cell (0 = goal, -1 unreached).
    """
    if connectivity not in CONNECTIVITIES:
        raise ValueError(f"connectivity must be 4 or 8, got {connectivity}")
    ny, nx = passable.shape[:2]
    n = ny * nx
    cells = np.arange(n)
    iy, ix = np.divmod(cells, cells_x)
    edges = passable if connectivity == 4 else np.concatenate([passable, diagonal_passable(passable)], axis=2)
    offsets = (DIRECTION_OFFSETS + DIAGONAL_OFFSETS)[: edges.shape[2]]
    next_state = np.repeat(cells[:, None], len(offsets), axis=1)
    for d, (dx, dy) in enumerate(offsets):
        ok = edges.reshape(n, -1)[:, d]
        next_state[ok, d] = ((iy + dy) * cells_x + (ix + dx))[ok]
    cost = np.array([1.0] * 4 + [math.sqrt(2.0)] * (len(offsets) - 4))
    known = passable.reshape(n, 4).any(axis=1)
    hp = heuristic_backpropagation_weighted(
        next_state,
        cost,
        sorted({int(c) for c in goal_cells}),
        known=known,
        tie_key=None if tie_key is None else np.asarray(tie_key).reshape(n),
    )
    return hp.policy.reshape(ny, nx), hp.iteration.reshape(ny, nx)


@dataclass
class RobotHeuristic:
    """pi^H for every discrete state, from per-cell directions.

    Attributes:
        space: the state space the heuristic is defined on.
        direction: float64[cells_y, cells_x], map-frame angle to drive in each cell, NaN where undefined.
        iteration: int64[cells_y, cells_x], backpropagation iteration (0 = goal cell, -1 = unreached).
        sketch: bool[cells_y, cells_x], the thresholded visit map it was built from.
        goal_cells: the cell indices the propagation started from.
        policy: int64[n_states], pi^H(s) as a :class:`~haql_core.robot.MacroAction` value or ``NO_ACTION``.
    """

    space: StateSpace
    direction: np.ndarray
    iteration: np.ndarray
    sketch: np.ndarray
    goal_cells: list[int]
    policy: np.ndarray = None

    def __post_init__(self):
        if self.policy is None:
            self.policy = self._policy()

    def _policy(self) -> np.ndarray:
        sp = self.space
        sectors = sp.config.heading_sectors
        centres = np.array([sp.sector_centre(k) for k in range(sectors)])
        d = self.direction.reshape(-1)
        delta = wrap_angle(d[:, None] - centres[None, :])  # (cells, sectors), in (-pi, pi]
        left = (delta > 0.0) & (delta < math.pi)  # exactly opposite (delta = pi): turn right
        pol = np.where(left, int(MacroAction.TURN_LEFT), int(MacroAction.TURN_RIGHT))
        pol = np.where(np.abs(delta) < sp.sector_width / 2.0 - 1e-9, int(MacroAction.AHEAD), pol)
        pol = np.where(np.isnan(d)[:, None], NO_ACTION, pol)
        return pol.reshape(-1).astype(np.int64)

    @property
    def defined_cells(self) -> int:
        """Number of cells with a direction."""
        return int(np.isfinite(self.direction).sum())

    def action(self, state: int) -> int:
        """pi^H(state), or ``NO_ACTION``."""
        return int(self.policy[state])


def build_robot_heuristic(
    structure: StructureFromExploration,
    goal: GoalRegion,
    visit_threshold: float,
    min_moves: int = 1,
    connectivity: int = 8,
    tie_break: str = "wall",
) -> RobotHeuristic:
    """Heuristics from Exploration for the robot: sketch -> move graph -> Heuristic Backpropagation.

    Args:
        structure: the visit and move records of the first episodes.
        goal: goal region; every cell meeting it seeds the propagation (and counts as part of the sketch).
        visit_threshold: minimum visit count of a sketch cell.
        min_moves: minimum observed moves for an edge between two sketch cells.
        connectivity: 4 (the paper's side moves) or 8 (with corner-safe diagonals); see the module docstring.
        tie_break: ``order`` (fixed direction order) or ``wall`` (fewest bump records first).

    Returns:
        The :class:`RobotHeuristic`; ``defined_cells`` is 0 when the sketch does not reach the goal.
    """
    if tie_break not in TIE_BREAKS:
        raise ValueError(f"tie_break must be one of {', '.join(TIE_BREAKS)}, got {tie_break!r}")
    sp = structure.space
    cx = sp.config.cells_x
    goal_cells = goal.cells(sp)
    sketch = structure.sketch(visit_threshold).copy()
    forced = sketch.copy()
    for g in goal_cells:
        forced.flat[g] = True
    saved = structure.visits
    try:  # treat the goal cells as sketch cells for the passability test
        structure.visits = np.where(forced, np.maximum(saved, visit_threshold), saved)
        passable = structure.passable(visit_threshold, min_moves)
    finally:
        structure.visits = saved
    if connectivity == 4 and tie_break == "order":  # the paper's breadth-first version
        dir_idx, iteration = heuristic_backpropagation_cells(passable, goal_cells, cx)
    else:
        bumps = structure.failures.sum(axis=2).astype(np.float64) if tie_break == "wall" else None
        dir_idx, iteration = heuristic_backpropagation_cells_weighted(passable, goal_cells, cx, connectivity, bumps)
    direction = np.where(dir_idx >= 0, np.take(np.array(MOVE_ANGLES), np.maximum(dir_idx, 0)), np.nan)
    gx = 0.5 * (goal.x_min + goal.x_max)
    gy = 0.5 * (goal.y_min + goal.y_max)
    for g in goal_cells:
        iy, ix = divmod(g, cx)
        x, y = sp.cell_centre(g)
        direction[iy, ix] = math.atan2(gy - y, gx - x) if (x, y) != (gx, gy) else 0.0
    return RobotHeuristic(
        space=sp, direction=direction, iteration=iteration, sketch=sketch, goal_cells=list(goal_cells)
    )
