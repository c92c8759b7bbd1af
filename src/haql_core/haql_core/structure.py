"""Structure from Exploration, Bianchi et al. (2008), Sec. 4.1 and 6.1.1.

Every executed move is annotated: visits per state, and per (state, action) how many times the move was tried
and how many times it failed (the agent stayed in place because a wall blocked it). From these counts a map
sketch is derived:

* thick walls: the visited cells (Fig. 5) -- a never visited cell is treated as a wall;
* thin walls: between two visited neighbours a passage is open unless moves across it were seen to fail;
* noisy case (Sec. 6.3): visit counts are thresholded (``min_visits`` / ``min_fraction``) before use.

The sketch is a ``known_next_state[S, 4]`` table (unknown moves stay in place) plus a ``known[S]`` mask,
the input of :func:`haql_core.heuristic.heuristic_backpropagation`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .gridworld import ACTION_DELTAS, OPPOSITE

__all__ = ["MapSketch", "StructureRecord"]


@dataclass(frozen=True)
class MapSketch:
    """A map estimated from exploration (Sec. 4.1).

    Attributes:
        known: bool[S], states believed free (visited often enough).
        next_state: int32[S, 4], believed successor; moves into unknown cells or across observed walls stay.
    """

    known: np.ndarray
    next_state: np.ndarray


@dataclass
class StructureRecord:
    """Counters of "Structure from Exploration" (Sec. 4.1), updated in place by the kernels.

    Attributes:
        rows, cols: grid shape (state s = row * cols + col).
        visits: int64[S], times each state was occupied (start of an episode and after every move).
        tried: int64[S, 4], times action a was executed in state s.
        failed: int64[S, 4], times that move left the agent in place (blocked by a wall or the border).
    """

    rows: int
    cols: int
    visits: np.ndarray = field(default=None)  # type: ignore[assignment]
    tried: np.ndarray = field(default=None)  # type: ignore[assignment]
    failed: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self):
        S = self.rows * self.cols
        if self.visits is None:
            self.visits = np.zeros(S, dtype=np.int64)
        if self.tried is None:
            self.tried = np.zeros((S, 4), dtype=np.int64)
        if self.failed is None:
            self.failed = np.zeros((S, 4), dtype=np.int64)

    @property
    def n_states(self) -> int:
        """S = rows * cols."""
        return self.rows * self.cols

    @property
    def succeeded(self) -> np.ndarray:
        """int64[S, 4]: moves that changed the state."""
        return self.tried - self.failed

    def record(self, s: int, a: int, s2: int) -> None:
        """Annotate one executed move (the per-step twin of the kernel's counters)."""
        self.tried[s, a] += 1
        if s2 == s:
            self.failed[s, a] += 1
        self.visits[s2] += 1

    def record_visit(self, s: int) -> None:
        """Count an occupation of ``s`` without a move (episode start)."""
        self.visits[s] += 1

    def reset(self) -> None:
        """Forget everything."""
        self.visits[:] = 0
        self.tried[:] = 0
        self.failed[:] = 0

    def copy(self) -> StructureRecord:
        """Independent copy."""
        return StructureRecord(
            self.rows,
            self.cols,
            self.visits.copy(),
            self.tried.copy(),
            self.failed.copy(),
        )

    def visited(self, min_visits: int = 1, min_fraction: float = 0.0) -> np.ndarray:
        """bool[S]: cells visited at least ``min_visits`` times and with visit frequency >= ``min_fraction``.

        ``min_fraction`` is relative to the total of all visits (the thresholding of Sec. 6.3).
        """
        total = max(int(self.visits.sum()), 1)
        return (self.visits >= min_visits) & (self.visits / total >= min_fraction)

    def blocked_moves(self) -> np.ndarray:
        """bool[S, 4]: moves observed to fail more often than to succeed (walls, Sec. 4.1)."""
        return self.failed > self.succeeded

    def sketch(self, min_visits: int = 1, min_fraction: float = 0.0, extra_known=None) -> MapSketch:
        """Map sketch from visited cells and blocked moves (Sec. 6.1.1).

        Args:
            min_visits: visit-count threshold for a cell to count as known free.
            min_fraction: visit-frequency threshold (fraction of all visits), Sec. 6.3.
            extra_known: optional state indices/mask forced known (e.g. the goal states).
        """
        S, rows, cols = self.n_states, self.rows, self.cols
        known = self.visited(min_visits, min_fraction)
        if extra_known is not None:
            extra = np.asarray(extra_known)
            if extra.dtype == bool:
                known = known | extra.ravel()
            else:
                known = known.copy()
                known[extra.astype(np.int64)] = True
        blocked = self.blocked_moves()
        r, c = np.divmod(np.arange(S), cols)
        ns = np.repeat(np.arange(S, dtype=np.int32)[:, None], 4, axis=1)
        for a in range(4):
            dr, dc = ACTION_DELTAS[a]
            nr, nc = r + dr, c + dc
            inside = (nr >= 0) & (nr < rows) & (nc >= 0) & (nc < cols)
            t = np.where(inside, nr.clip(0, rows - 1) * cols + nc.clip(0, cols - 1), 0)
            ok = inside & known & known[t] & ~blocked[:, a] & ~blocked[t, OPPOSITE[a]]
            ns[ok, a] = t[ok]
        return MapSketch(known=known, next_state=ns)
