"""Structure from Exploration for the robot (Bianchi et al. (2008), Sec. 4.1, 6.1.1 and 6.3, Fig 21).

Two records are kept from the stream of pose estimates the learner acts on:

* **visit counts** per cell -- "every time the robot visits a cell, a frequency counter for that cell is
  incremented" (Sec. 6.3); thresholding them gives the map *sketch* of Fig 21;
* **observed cell-to-cell moves** -- "for every move a record of success or failure (in the case of an
  obstacle blocking the move) is done" (Sec. 4.1): a success is two consecutive estimates in 4-adjacent
  cells, a failure is a translation action that bumped, attributed to the neighbour the robot was heading to.
  A 0.5 m move that cuts a cell corner (two consecutive estimates in diagonal cells) is recorded as the two
  moves it made, through the cell its straight segment enters first; without this, the goal corner, which
  episodes end in and enter mostly diagonally, was often joined to nothing and the heuristic came out empty
  (2 of 30 HAQL sessions of a full run: 4 of 400 cells defined, 13,000+ steps per episode).

Implementation note (issue 7): a sketch made of visited cells alone joins the two sides of a thin interior
wall (the robot visits both), and Heuristic Backpropagation over it points into the wall. The passable
structure is therefore the set of 4-adjacent sketch-cell pairs between which moves were *observed*
(:meth:`StructureFromExploration.passable`) and whose successes outnumber their recorded failures.
"""

from __future__ import annotations

import math

import numpy as np

from .state import StateSpace

__all__ = [
    "DIAGONAL_ANGLES",
    "DIAGONAL_OFFSETS",
    "DIRECTION_ANGLES",
    "DIRECTION_OFFSETS",
    "StructureFromExploration",
    "diagonal_passable",
]

DIRECTION_OFFSETS = ((1, 0), (0, 1), (-1, 0), (0, -1))
"""(dx, dy) cell offsets of the four move directions: 0 = +x (east), 1 = +y (north), 2 = -x, 3 = -y."""

DIRECTION_ANGLES = (0.0, math.pi / 2.0, math.pi, -math.pi / 2.0)
"""Map-frame angle (radians) of each move direction."""

DIAGONAL_OFFSETS = ((1, 1), (-1, 1), (-1, -1), (1, -1))
"""(dx, dy) cell offsets of the four diagonal moves: NE, NW, SW, SE (directions 4-7 of an 8-connected grid)."""

DIAGONAL_ANGLES = (math.pi / 4.0, 3.0 * math.pi / 4.0, -3.0 * math.pi / 4.0, -math.pi / 4.0)
"""Map-frame angle (radians) of each diagonal move."""


def diagonal_passable(passable: np.ndarray) -> np.ndarray:
    """Diagonal edges of a 4-connected passability graph: bool[cells_y, cells_x, 4] in :data:`DIAGONAL_OFFSETS` order.

    A diagonal from a cell to its corner neighbour is passable only when both side cells are passable from
    both ends, i.e. all four side edges of the 2 x 2 block are passable: the move never cuts the corner of a
    wall (or of an unexplored cell).
    """
    ny, nx = passable.shape[:2]
    out = np.zeros((ny, nx, 4), dtype=bool)
    for j, (dx, dy) in enumerate(DIAGONAL_OFFSETS):
        ex = DIRECTION_OFFSETS.index((dx, 0))
        ey = DIRECTION_OFFSETS.index((0, dy))
        for iy, ix, jy, jx in _neighbour_pairs(ny, nx, dx, dy):
            out[iy, ix, j] = bool(
                passable[iy, ix, ex] and passable[iy, jx, ey] and passable[iy, ix, ey] and passable[jy, ix, ex]
            )
    return out


def _neighbour_pairs(ny: int, nx: int, dx: int, dy: int):
    """Every ``(iy, ix, jy, jx)`` of a cell and its neighbour at offset ``(dx, dy)`` inside an ny x nx grid."""
    for iy in range(max(0, -dy), min(ny, ny - dy)):
        for ix in range(max(0, -dx), min(nx, nx - dx)):
            yield iy, ix, iy + dy, ix + dx


def direction_of_angle(theta: float) -> int:
    """Nearest of the four move directions to a heading (radians)."""
    return int(math.floor((theta + math.pi / 4.0) / (math.pi / 2.0))) % 4


def translation_heading(theta_before: float, translation: int) -> float:
    """Direction of travel of a translation action: the heading ahead (+1), the opposite backwards (-1)."""
    return theta_before if translation > 0 else theta_before + math.pi


class StructureFromExploration:
    """Visit counts and observed moves on the learner's cell grid.

    Attributes:
        visits: int64[cells_y, cells_x]; number of pose estimates that fell in each cell.
        moves: int64[cells_y, cells_x, 4]; observed successful moves from a cell to its neighbour in each
            direction (see :data:`DIRECTION_OFFSETS`).
        failures: int64[cells_y, cells_x, 4]; translation actions from a cell towards a neighbour that bumped.
    """

    def __init__(self, space: StateSpace):
        """Empty records on the grid of ``space``."""
        self.space = space
        c = space.config
        self.visits = np.zeros((c.cells_y, c.cells_x), dtype=np.int64)
        self.moves = np.zeros((c.cells_y, c.cells_x, 4), dtype=np.int64)
        self.failures = np.zeros((c.cells_y, c.cells_x, 4), dtype=np.int64)
        self._last: tuple[int, int] | None = None
        self._last_xy: tuple[float, float] | None = None

    def start_episode(self, x: float, y: float) -> None:
        """Record the first pose estimate of an episode (a visit, no move: the reset is not a move)."""
        self._last = self.space.cell_xy(x, y)
        self._last_xy = (float(x), float(y))
        self.visits[self._last[1], self._last[0]] += 1

    def observe(
        self, x: float, y: float, theta_before: float | None = None, translation: int = 0, bumped: bool = False
    ) -> None:
        """Record the pose estimate after one action.

        Args:
            x: estimated x after the action, metres.
            y: estimated y after the action, metres.
            theta_before: estimated heading before the action (radians); needed to attribute a failure.
            translation: +1 for a forward action, -1 for a backward one, 0 for a turn.
            bumped: the action was stopped by an obstacle.
        """
        cell = self.space.cell_xy(x, y)
        self.visits[cell[1], cell[0]] += 1
        last = self._last
        if last is not None:
            dx, dy = cell[0] - last[0], cell[1] - last[1]
            if abs(dx) + abs(dy) == 1:
                d = DIRECTION_OFFSETS.index((dx, dy))
                self.moves[last[1], last[0], d] += 1
            elif abs(dx) == 1 and abs(dy) == 1 and self._last_xy is not None:
                via = self._corner_cell(last, (dx, dy), self._last_xy, (float(x), float(y)))
                self.moves[last[1], last[0], DIRECTION_OFFSETS.index((via[0] - last[0], via[1] - last[1]))] += 1
                self.moves[via[1], via[0], DIRECTION_OFFSETS.index((cell[0] - via[0], cell[1] - via[1]))] += 1
            elif dx == 0 and dy == 0 and bumped and translation != 0 and theta_before is not None:
                d = direction_of_angle(translation_heading(theta_before, translation))
                self.failures[last[1], last[0], d] += 1
        self._last = cell
        self._last_xy = (float(x), float(y))

    def _corner_cell(self, last, step, xy0, xy1) -> tuple[int, int]:
        """The cell a straight segment from ``xy0`` (in cell ``last``) to ``xy1`` (diagonal cell) passes through."""
        c = self.space.config
        bx = c.origin_x + (last[0] + (1 if step[0] > 0 else 0)) * c.cell_size  # the x border it crosses
        by = c.origin_y + (last[1] + (1 if step[1] > 0 else 0)) * c.cell_size
        ddx, ddy = xy1[0] - xy0[0], xy1[1] - xy0[1]
        tx = (bx - xy0[0]) / ddx if ddx != 0.0 else math.inf
        ty = (by - xy0[1]) / ddy if ddy != 0.0 else math.inf
        return (last[0] + step[0], last[1]) if tx <= ty else (last[0], last[1] + step[1])

    def sketch(self, visit_threshold: float) -> np.ndarray:
        """Thresholded visit frequencies: bool[cells_y, cells_x], True where ``visits >= visit_threshold``."""
        return self.visits >= visit_threshold

    def passable(self, visit_threshold: float, min_moves: int = 1) -> np.ndarray:
        """Undirected passable edges between sketch cells: bool[cells_y, cells_x, 4].

        ``out[iy, ix, d]`` is True when cell ``(ix, iy)`` and its neighbour in direction ``d`` are both in the
        sketch, at least ``min_moves`` moves were observed between them (either way), and those successes
        are not outnumbered by bumps recorded between the two cells. Symmetric by construction.
        """
        sk = self.sketch(visit_threshold)
        ny, nx = sk.shape
        out = np.zeros((ny, nx, 4), dtype=bool)
        for d, (dx, dy) in enumerate(DIRECTION_OFFSETS):
            opp = (d + 2) % 4
            for iy, ix, jy, jx in _neighbour_pairs(ny, nx, dx, dy):
                if not (sk[iy, ix] and sk[jy, jx]):
                    continue
                ok = self.moves[iy, ix, d] + self.moves[jy, jx, opp]
                bad = self.failures[iy, ix, d] + self.failures[jy, jx, opp]
                out[iy, ix, d] = ok >= min_moves and ok >= bad
        return out
