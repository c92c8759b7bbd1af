"""Design of the grid-world maps of Bianchi et al. (2008), Sec. 6.2 (Figs 10, 13, 17).

The paper only shows pictures: "nine different configurations of a room with walls" of 55 x 55 positions
with the goal in the upper-left corner (Fig 10), a room with one horizontal wall with hallways at both ends
whose right hallway is closed from episode 10 (Fig 13; ours adds a secondary wall so that the closure matters,
see :func:`modified_env_walls`), and a room with walls whose goal moves from the
upper-right to the lower-left corner (Sec. 6.2.3). These functions draw our versions of them with long
one-cell-thick wall segments and doors 3 cells wide. The shipped ASCII files in ``maps/`` were written by
:func:`write_all` and a test checks that they still match; the outer boundary of the grid is the room's
wall (moves off the grid fail), so every map has 55 x 55 positions.

Run ``python -m haql_core.experiments.map_design DIR`` to rewrite the files.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

SIZE = 55
"""Rows and columns of every map (Sec. 6.2.1: "a 55 x 55 positions environment")."""

DOOR = 3
"""Width of a door / gap in a wall segment, cells."""


def _hwall(w: np.ndarray, row: int, c0: int, c1: int, doors: tuple[int, ...] = ()) -> None:
    """Horizontal wall on ``row`` from column ``c0`` to ``c1`` inclusive, with doors starting at ``doors``."""
    w[row, c0 : c1 + 1] = True
    for d in doors:
        w[row, d : d + DOOR] = False


def _vwall(w: np.ndarray, col: int, r0: int, r1: int, doors: tuple[int, ...] = ()) -> None:
    """Vertical wall on ``col`` from row ``r0`` to ``r1`` inclusive, with doors starting at ``doors``."""
    w[r0 : r1 + 1, col] = True
    for d in doors:
        w[d : d + DOOR, col] = False


def room_walls(config: int) -> np.ndarray:
    """Wall mask of room configuration ``config`` (1..9) of Sec. 6.2.1 / Fig 10."""
    n = SIZE
    w = np.zeros((n, n), dtype=bool)
    last = n - 1
    if config == 1:  # one vertical wall, door near the bottom
        _vwall(w, 27, 0, last, doors=(44,))
    elif config == 2:  # one horizontal wall, door near the right end
        _hwall(w, 27, 0, last, doors=(44,))
    elif config == 3:  # a cross: four rooms, one door in each arm
        _vwall(w, 27, 0, last, doors=(12, 40))
        _hwall(w, 27, 0, last, doors=(8, 44))
    elif config == 4:  # two vertical walls, doors alternating bottom / top (zig-zag)
        _vwall(w, 18, 0, last, doors=(48,))
        _vwall(w, 36, 0, last, doors=(4,))
    elif config == 5:  # two horizontal walls, doors alternating right / left
        _hwall(w, 18, 0, last, doors=(48,))
        _hwall(w, 36, 0, last, doors=(4,))
    elif config == 6:  # the goal's corner room closed on two sides, doors far from the goal
        _hwall(w, 22, 0, 22, doors=(16,))
        _vwall(w, 22, 0, 22, doors=(16,))
        _hwall(w, 40, 10, last)
        _vwall(w, 40, 10, 40, doors=(30,))
    elif config == 7:  # nested rooms: concentric partial walls around the goal corner
        _hwall(w, 14, 0, 14)
        _vwall(w, 14, 0, 14, doors=(5,))
        _hwall(w, 30, 0, 30, doors=(22,))
        _vwall(w, 30, 0, 30)
        _hwall(w, 44, 0, 44)
        _vwall(w, 44, 0, 44, doors=(20,))
    elif config == 8:  # horizontal wall with a left door, two offset vertical walls
        _hwall(w, 27, 0, last, doors=(8,))
        _vwall(w, 27, 0, 26, doors=(4,))
        _vwall(w, 36, 28, last, doors=(48,))
    elif config == 9:  # comb: walls hanging from the top and standing on the bottom
        for col, from_top in ((10, True), (20, False), (30, True), (40, False)):
            if from_top:
                _vwall(w, col, 0, 44)
            else:
                _vwall(w, col, 10, last)
    else:
        raise ValueError(f"room configuration must be 1..9, got {config}")
    return w


MODIFIED_ENV_WALL_ROW = 27
"""Row of the horizontal wall of the Sec. 6.2.2 map (hallways at its left and right ends)."""

MODIFIED_ENV_DIVIDER = (27, 51)
"""Column and last row of the secondary wall of the Sec. 6.2.2 map: it hangs from the horizontal wall down to
row 51, leaving a 3-cell door (rows 52-54) at the bottom."""


def modified_env_walls(closed: bool) -> np.ndarray:
    """Wall mask of Sec. 6.2.2 / Fig 13: a horizontal wall with hallways at its left and right ends.

    The main feature is the wall on row 27 with 3-cell hallways at both ends (columns 0-2 and 52-54). A
    secondary vertical wall hangs from it in column 27 down to row 51 (door at the bottom, rows 52-54), as the
    rooms of Fig 10 have secondary walls. Without it no cell's shortest route to the upper-left goal would
    be strictly shorter through the right hallway on a 4-connected grid, and closing that hallway would make
    the heuristic wrong only in the ~3 cells right below it. With it, the cells of the lower-right room
    near the wall (about a half-triangle, ~12 % of the map) go through the right hallway before the change
    and must go round the divider and through the left hallway after it: there the heuristic built from
    episodes 1-9 is wrong (Sec. 6.2.2: "a heuristic that is not completely adequate").

    Args:
        closed: False for Fig 13-a (both hallways open, episodes 1-9), True for Fig 13-b (right hallway
            closed, episode 10 onwards).
    """
    w = np.zeros((SIZE, SIZE), dtype=bool)
    row = MODIFIED_ENV_WALL_ROW
    _hwall(w, row, DOOR, SIZE - 1 if closed else SIZE - 1 - DOOR)
    col, last = MODIFIED_ENV_DIVIDER
    _vwall(w, col, row + 1, last)
    return w


def goal_repositioning_walls() -> np.ndarray:
    """Wall mask of the room of Sec. 6.2.3 (goal moved from the upper-right to the lower-left corner).

    Four rooms (the cross of room configuration 3) with two doors in each wall. On this map, with the
    paper's eta = 1, a few sessions get trapped after the goal moves (see the experiments README); on a
    three-wall design we tried first no session was trapped, so the map is part of the result.
    """
    return room_walls(3)


def to_ascii(walls: np.ndarray, goal: tuple[int, int]) -> str:
    """ASCII map text: ``#`` wall, ``.`` free, ``G`` goal; row 0 is the top line."""
    rows = []
    for r in range(walls.shape[0]):
        line = ["#" if walls[r, c] else "." for c in range(walls.shape[1])]
        if r == goal[0]:
            line[goal[1]] = "G"
        rows.append("".join(line))
    return "\n".join(rows) + "\n"


UPPER_LEFT = (0, 0)
UPPER_RIGHT = (0, SIZE - 1)
LOWER_LEFT = (SIZE - 1, 0)


def designed_maps() -> dict[str, str]:
    """All shipped maps: file name -> ASCII text."""
    out = {f"room_{k}.txt": to_ascii(room_walls(k), UPPER_LEFT) for k in range(1, 10)}
    out["modified_env_open.txt"] = to_ascii(modified_env_walls(False), UPPER_LEFT)
    out["modified_env_closed.txt"] = to_ascii(modified_env_walls(True), UPPER_LEFT)
    out["goal_repositioning_before.txt"] = to_ascii(goal_repositioning_walls(), UPPER_RIGHT)
    out["goal_repositioning_after.txt"] = to_ascii(goal_repositioning_walls(), LOWER_LEFT)
    return out


def write_all(directory: Path) -> None:
    """Write every designed map into ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    for name, text in designed_maps().items():
        (directory / name).write_text(text)


if __name__ == "__main__":
    write_all(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent / "maps")
