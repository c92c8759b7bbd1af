"""Grid worlds of Bianchi et al. (2008), Sec. 6: N x M cells, four global actions, walls and goals.

Two wall kinds are supported:

* **thick walls** (whole cells), read from ASCII maps: one line per row, all rows the same length,
  ``#`` wall, ``.`` free, ``G`` goal (:meth:`GridWorld.from_ascii`, :meth:`GridWorld.load`);
* **thin walls** (walls on cell borders), read from the classic maze drawing: an R x C maze drawn on
  (2R+1) x (2C+1) characters, cells at odd row/column positions, ``|`` or ``-`` between two cells blocks
  that passage, ``+`` at corners, ``G`` marks goal cells (:meth:`GridWorld.from_maze_ascii`).

State index ``s = row * cols + col`` with row 0 the *top* line of the ASCII map. A move into a wall or off the
grid leaves the agent in place (Sec. 6). Worlds are immutable values; ``with_*`` methods return changed copies,
which is how experiments 6.2.2 (close a passage) and 6.2.3 (move the goal) change the world between episodes.
"""

from __future__ import annotations

import warnings
from importlib import resources
from enum import IntEnum
from functools import cached_property
from pathlib import Path

import numpy as np

__all__ = ["ACTION_DELTAS", "OPPOSITE", "Action", "GridWorld", "MapError", "MapWarning", "packaged_map"]


class Action(IntEnum):
    """The four actions of Sec. 6, in global coordinates (N is towards row 0, the top of the map)."""

    N = 0
    S = 1
    E = 2
    W = 3


#: (d_row, d_col) of each action, indexed by :class:`Action`.
ACTION_DELTAS = np.array([(-1, 0), (1, 0), (0, 1), (0, -1)], dtype=np.int64)
#: The reverse action of each action (N<->S, E<->W).
OPPOSITE = np.array([Action.S, Action.N, Action.W, Action.E], dtype=np.int64)


class MapError(ValueError):
    """A malformed map; the message reads ``"FILE:LINE: problem"``."""


class MapWarning(UserWarning):
    """A map that is usable but suspicious (e.g. free cells from which no goal can be reached)."""


def _err(name: str, line: int, msg: str) -> MapError:
    return MapError(f"{name}:{line}: {msg}")


class GridWorld:
    """A deterministic grid world (Bianchi et al. (2008), Sec. 6, Fig. 3).

    Attributes:
        rows: number of rows (row 0 = top line of the map).
        cols: number of columns.
        wall: bool[rows, cols], thick-wall cells.
        goal: bool[rows, cols], goal (final) cells.
        blocked: bool[rows, cols, 4], thin walls: ``blocked[r, c, a]`` forbids action ``a`` out of cell (r, c).
            Always symmetric (the reverse move is blocked too).
        name: where the world came from (file name), used in messages.
    """

    def __init__(self, wall, goal, blocked=None, name: str = "<world>"):
        wall = np.array(wall, dtype=bool)
        goal = np.array(goal, dtype=bool)
        if wall.ndim != 2 or goal.shape != wall.shape:
            raise ValueError("wall and goal must be 2-D bool arrays of the same shape")
        if blocked is None:
            blocked = np.zeros(wall.shape + (4,), dtype=bool)
        blocked = np.array(blocked, dtype=bool)
        if blocked.shape != wall.shape + (4,):
            raise ValueError("blocked must have shape (rows, cols, 4)")
        if np.any(wall & goal):
            raise ValueError("a cell cannot be both wall and goal")
        self.rows, self.cols = (int(x) for x in wall.shape)
        self.wall = wall
        self.goal = goal
        self.blocked = blocked
        self.name = name
        for arr in (self.wall, self.goal, self.blocked):
            arr.setflags(write=False)

    # ------------------------------------------------------------------ derived tables
    @property
    def n_states(self) -> int:
        """Number of states S = rows * cols (wall cells included, they are simply never entered)."""
        return self.rows * self.cols

    @cached_property
    def next_state(self) -> np.ndarray:
        """int32[S, 4]: deterministic successor of every (state, action); blocked moves stay in place."""
        rows, cols = self.rows, self.cols
        r, c = np.divmod(np.arange(self.n_states), cols)
        out = np.empty((self.n_states, 4), dtype=np.int32)
        free = ~self.wall.ravel()
        blocked = self.blocked.reshape(-1, 4)
        for a in range(4):
            dr, dc = ACTION_DELTAS[a]
            nr, nc = r + dr, c + dc
            inside = (nr >= 0) & (nr < rows) & (nc >= 0) & (nc < cols)
            target = np.where(inside, nr.clip(0, rows - 1) * cols + nc.clip(0, cols - 1), 0)
            ok = inside & free & ~blocked[:, a]
            ok &= free[target]
            out[:, a] = np.where(ok, target, np.arange(self.n_states))
        out.setflags(write=False)
        return out

    @cached_property
    def is_goal(self) -> np.ndarray:
        """bool[S]: goal (terminal) states."""
        g = self.goal.ravel().copy()
        g.setflags(write=False)
        return g

    @cached_property
    def is_free(self) -> np.ndarray:
        """bool[S]: cells that are not thick walls."""
        f = ~self.wall.ravel()
        f.setflags(write=False)
        return f

    @cached_property
    def goal_distance(self) -> np.ndarray:
        """int32[S]: shortest number of moves to the nearest goal (-1 if no goal is reachable / wall)."""
        dist = np.full(self.n_states, -1, dtype=np.int32)
        frontier = np.flatnonzero(self.is_goal)
        dist[frontier] = 0
        ns = self.next_state
        free = self.is_free
        k = 0
        while True:
            k += 1
            hit = (dist[ns] == k - 1).any(axis=1) & (dist == -1) & free
            if not hit.any():
                break
            dist[hit] = k
        dist.setflags(write=False)
        return dist

    @cached_property
    def start_states(self) -> np.ndarray:
        """int32[n]: free non-goal states from which a goal is reachable (episode starts, Sec. 6).

        Free cells that cannot reach any goal are excluded, otherwise an episode started there would
        never end (the loaders warn about them).
        """
        d = self.goal_distance
        st = np.flatnonzero(self.is_free & ~self.is_goal & (d > 0)).astype(np.int32)
        st.setflags(write=False)
        return st

    @property
    def goal_states(self) -> np.ndarray:
        """int64[k]: indices of the goal states."""
        return np.flatnonzero(self.is_goal)

    @property
    def n_unreachable(self) -> int:
        """Number of free non-goal cells from which no goal can be reached."""
        return int(np.count_nonzero(self.is_free & ~self.is_goal & (self.goal_distance < 0)))

    def mean_shortest_path(self) -> float:
        """Expected shortest-path length from a uniformly random start state (the optimum of Sec. 6.2)."""
        return float(self.goal_distance[self.start_states].mean())

    def state(self, row: int, col: int) -> int:
        """State index of cell (row, col)."""
        return int(row) * self.cols + int(col)

    def cell(self, s: int) -> tuple[int, int]:
        """(row, col) of state ``s``."""
        return divmod(int(s), self.cols)

    # ------------------------------------------------------------------ changed copies
    def _cells_to_mask(self, cells) -> np.ndarray:
        arr = np.asarray(cells)
        if arr.dtype == bool and arr.shape == (self.rows, self.cols):
            return arr.copy()
        if arr.dtype == bool and arr.shape == (self.n_states,):
            return arr.reshape(self.rows, self.cols).copy()
        mask = np.zeros((self.rows, self.cols), dtype=bool)
        arr = np.asarray(cells, dtype=np.int64)
        if arr.ndim == 1:  # state indices
            mask.ravel()[arr] = True
        elif arr.ndim == 2 and arr.shape[1] == 2:  # (row, col) pairs
            mask[arr[:, 0], arr[:, 1]] = True
        else:
            raise ValueError("cells must be a bool mask, state indices or (row, col) pairs")
        return mask

    def with_goals(self, goals) -> GridWorld:
        """Copy with a new goal set (bool mask [rows, cols] or [S], state indices, or (row, col) pairs).

        Used for goal repositioning (Sec. 6.2.3) and the multi-goal heuristics of Figs. 7 and 9.
        """
        mask = self._cells_to_mask(goals)
        if np.any(mask & self.wall):
            raise ValueError("a goal cannot be placed on a wall cell")
        return GridWorld(self.wall, mask, self.blocked, self.name)

    def with_walls(self, wall_mask) -> GridWorld:
        """Copy with a new thick-wall mask (e.g. closing a hallway, Sec. 6.2.2); goals on walls are removed."""
        wall = self._cells_to_mask(wall_mask)
        return GridWorld(wall, self.goal & ~wall, self.blocked, self.name)

    def with_blocked_passage(self, row: int, col: int, action: int, blocked: bool = True) -> GridWorld:
        """Copy with the thin wall between (row, col) and its neighbour in direction ``action`` set/removed.

        Both directions are changed, so thin walls stay symmetric.
        """
        a = int(action)
        dr, dc = ACTION_DELTAS[a]
        nr, nc = row + dr, col + dc
        if not (0 <= row < self.rows and 0 <= col < self.cols and 0 <= nr < self.rows and 0 <= nc < self.cols):
            raise ValueError(f"no passage from ({row}, {col}) towards {Action(a).name}")
        b = self.blocked.copy()
        b[row, col, a] = blocked
        b[nr, nc, OPPOSITE[a]] = blocked
        return GridWorld(self.wall, self.goal, b, self.name)

    def __eq__(self, other) -> bool:
        if not isinstance(other, GridWorld):
            return NotImplemented
        return (
            np.array_equal(self.wall, other.wall)
            and np.array_equal(self.goal, other.goal)
            and np.array_equal(self.blocked, other.blocked)
        )

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return (
            f"GridWorld({self.name!r}, {self.rows}x{self.cols}, {int(self.wall.sum())} wall cells, "
            f"{int(self.blocked.sum()) // 2} thin walls, {int(self.goal.sum())} goals)"
        )

    # ------------------------------------------------------------------ ASCII I/O
    @classmethod
    def from_ascii(cls, text: str, name: str = "<string>") -> GridWorld:
        """Parse a thick-wall map: one line per row, ``#`` wall, ``.`` free, ``G`` goal.

        Leading/trailing blank lines, a UTF-8 BOM and CRLF (or CR) line ends are accepted; a blank line
        *inside* the map, tabs or trailing spaces are errors. Raises:
            MapError: ragged rows, unknown characters, no goal, no free cell, or no start cell that can
                reach a goal ("FILE:LINE: problem"). Free cells that cannot reach a goal only raise a
                :class:`MapWarning` with their number.
        """
        lines, first = _map_lines(text)
        if not lines:
            raise _err(name, 1, "empty map")
        width = len(lines[0])
        for i, ln in enumerate(lines):
            if ln.strip() == "":
                raise _err(name, first + i, "blank line inside the map (rows must be contiguous)")
            if len(ln) != width:
                raise _err(
                    name,
                    first + i,
                    f"ragged rows: row has {len(ln)} characters, expected {width}",
                )
            for j, ch in enumerate(ln):
                if ch not in "#.G":
                    raise _err(
                        name,
                        first + i,
                        f"unknown character {ch!r} at column {j + 1} (expected '#', '.' or 'G')",
                    )
        grid = np.array([list(ln) for ln in lines])
        world = cls(grid == "#", grid == "G", name=name)
        world._validate(len(lines))
        return world

    @classmethod
    def from_maze_ascii(cls, text: str, name: str = "<string>") -> GridWorld:
        """Parse a thin-wall maze drawing: R x C cells drawn on (2R+1) x (2C+1) characters.

        Cells sit at odd (row, column) positions and are ``' '``, ``.`` (free), ``G`` (goal) or ``#``
        (a whole blocked cell); ``|`` (between horizontal neighbours) or ``-`` (between vertical
        neighbours) blocks that passage, a space leaves it open; ``+`` marks corners. Lines shorter than the
        longest one are padded with spaces (editors strip trailing blanks; trailing blanks are ignored).
        Leading/trailing blank lines, a BOM and CRLF line ends are accepted; a blank line inside the drawing
        is an error (it would silently open a whole row of passages). Example (2 x 3, goal top right)::

            +-+-+-+
            |   |G|
            + +-+ +
            |     |
            +-+-+-+

        Raises:
            MapError: even number of lines/columns, blank lines inside, unknown characters (tabs included),
                misplaced wall characters, no goal.
        """
        lines, first = _map_lines(text)
        if not lines:
            raise _err(name, 1, "empty maze")
        # trailing blanks are the same as the padding below (editors add or strip them)
        lines = [ln.rstrip(" ") for ln in lines]
        for i, ln in enumerate(lines):
            if ln.strip() == "":  # would silently open a whole row of passages
                raise _err(
                    name,
                    first + i,
                    "blank line inside the maze drawing (lines must be contiguous)",
                )
        height = len(lines)
        width = max(len(ln) for ln in lines)
        if height % 2 == 0 or height < 3:
            raise _err(
                name,
                first + height - 1,
                f"a maze needs an odd number (>= 3) of lines (2R+1), got {height}",
            )
        if width % 2 == 0 or width < 3:
            longest = max(range(height), key=lambda i: len(lines[i]))
            raise _err(name, first + longest, f"a maze needs an odd line width (2C+1), got {width}")
        chars = np.array([list(ln.ljust(width)) for ln in lines])
        R, C = height // 2, width // 2
        wall = np.zeros((R, C), dtype=bool)
        goal = np.zeros((R, C), dtype=bool)
        blocked = np.zeros((R, C, 4), dtype=bool)
        for i in range(height):
            for j in range(width):
                ch = str(chars[i, j])
                where = f"unexpected character {ch!r} at column {j + 1}"
                if i % 2 == 1 and j % 2 == 1:  # a cell
                    if ch not in " .G#":
                        raise _err(name, first + i, where + " (a cell is ' ', '.', 'G' or '#')")
                    goal[i // 2, j // 2] = ch == "G"
                    wall[i // 2, j // 2] = ch == "#"
                elif i % 2 == 1:  # vertical border between (i//2, j//2 - 1) and (i//2, j//2)
                    if ch not in " |#":
                        raise _err(
                            name,
                            first + i,
                            where + " (between left/right cells use '|' or ' ')",
                        )
                    if ch != " " and 0 < j < width - 1:
                        r, c = i // 2, j // 2
                        blocked[r, c - 1, Action.E] = blocked[r, c, Action.W] = True
                elif j % 2 == 1:  # horizontal border between (i//2 - 1, j//2) and (i//2, j//2)
                    if ch not in " -#":
                        raise _err(
                            name,
                            first + i,
                            where + " (between upper/lower cells use '-' or ' ')",
                        )
                    if ch != " " and 0 < i < height - 1:
                        r, c = i // 2, j // 2
                        blocked[r - 1, c, Action.S] = blocked[r, c, Action.N] = True
                elif ch not in "+-| #":
                    raise _err(name, first + i, where + " (corners are '+')")
        world = cls(wall, goal, blocked, name=name)
        world._validate(height)
        return world

    @classmethod
    def load(cls, path) -> GridWorld:
        """Read a thick-wall ASCII map file (see :meth:`from_ascii`)."""
        return cls.from_ascii(_read(path), name=str(path))

    @classmethod
    def load_maze(cls, path) -> GridWorld:
        """Read a thin-wall maze drawing file (see :meth:`from_maze_ascii`)."""
        return cls.from_maze_ascii(_read(path), name=str(path))

    def _validate(self, n_lines: int) -> None:
        if not self.goal.any():
            raise _err(self.name, 1, "map has no goal cell ('G')")
        if not (self.is_free & ~self.is_goal).any():
            raise _err(self.name, 1, "map has no free non-goal cell")
        if self.start_states.size == 0:
            raise _err(self.name, 1, "no goal is reachable from any free cell")
        n = self.n_unreachable
        if n:
            warnings.warn(
                f"{self.name}: {n} free cell(s) cannot reach any goal; they are never used as start states",
                MapWarning,
                stacklevel=3,
            )
        entered = np.zeros(self.n_states, dtype=bool)
        entered[self.next_state[self.start_states].ravel()] = True
        n_goals = int(np.count_nonzero(self.is_goal & ~entered))
        if n_goals:
            warnings.warn(
                f"{self.name}: {n_goals} goal cell(s) cannot be reached from any free cell",
                MapWarning,
                stacklevel=3,
            )

    def to_ascii(self) -> str:
        """Thick-wall ASCII rendering (thin walls are not shown)."""
        out = np.full((self.rows, self.cols), ".")
        out[self.wall] = "#"
        out[self.goal] = "G"
        return "\n".join("".join(r) for r in out) + "\n"

    def to_maze_ascii(self) -> str:
        """Thin-wall maze drawing of this world (round-trips with :meth:`from_maze_ascii`)."""
        H, W = 2 * self.rows + 1, 2 * self.cols + 1
        ch = np.full((H, W), " ")
        ch[::2, ::2] = "+"
        ch[0, 1::2] = ch[-1, 1::2] = "-"
        ch[1::2, 0] = ch[1::2, -1] = "|"
        for r in range(self.rows):
            for c in range(self.cols):
                ch[2 * r + 1, 2 * c + 1] = "G" if self.goal[r, c] else ("#" if self.wall[r, c] else " ")
                if c + 1 < self.cols and self.blocked[r, c, Action.E]:
                    ch[2 * r + 1, 2 * c + 2] = "|"
                if r + 1 < self.rows and self.blocked[r, c, Action.S]:
                    ch[2 * r + 2, 2 * c + 1] = "-"
        return "\n".join("".join(row).rstrip() for row in ch) + "\n"


def _map_lines(text: str) -> tuple[list[str], int]:
    """Split map text into lines (BOM dropped, CRLF/CR line ends, leading/trailing blank lines skipped).

    Returns the lines and the 1-based file line number of the first one (for error messages).
    """
    text = text.removeprefix("\ufeff").replace("\r\n", "\n").replace("\r", "\n")
    lines = text.split("\n")
    while lines and lines[-1].strip() == "":
        lines.pop()
    first = 1
    while lines and lines[0].strip() == "":
        lines.pop(0)
        first += 1
    return lines, first


def _read(path) -> str:
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise _err(str(path), 0, "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise _err(str(path), 0, f"cannot read map ({exc.__class__.__name__}: {exc})") from None


def packaged_map(name: str) -> Path:
    """Path of a map shipped with the package (``room25.txt`` for Sec. 6.1, ``room55.txt`` for benchmarks)."""
    return Path(str(resources.files("haql_core").joinpath("maps", name)))
