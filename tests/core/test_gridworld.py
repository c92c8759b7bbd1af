"""Grid worlds (Bianchi et al. 2008, Sec. 6): ASCII maps, thin-wall mazes, moves, validation."""

import warnings

import numpy as np
import pytest

from haql_core.gridworld import Action, GridWorld, MapError, MapWarning

MAP = "....G\n.##..\n.....\n"


def test_thick_map_parsing_and_state_layout():
    w = GridWorld.from_ascii(MAP, name="m.txt")
    assert (w.rows, w.cols) == (3, 5)
    assert w.wall[1, 1] and w.wall[1, 2] and not w.wall[0, 1]
    assert w.goal_states.tolist() == [4]  # row 0 = top line, s = row * cols + col
    assert w.state(1, 3) == 8 and w.cell(8) == (1, 3)
    assert 4 not in w.start_states and w.state(1, 1) not in w.start_states
    assert len(w.start_states) == 15 - 2 - 1


def test_moves_walls_and_border_leave_agent_in_place():
    w = GridWorld.from_ascii(MAP)
    ns = w.next_state
    s = w.state(0, 1)
    assert ns[s, Action.N] == s  # off grid
    assert ns[s, Action.S] == s  # thick wall below
    assert ns[s, Action.E] == w.state(0, 2)
    assert ns[s, Action.W] == w.state(0, 0)
    assert ns[w.state(2, 0), Action.S] == w.state(2, 0)
    assert ns[w.state(2, 0), Action.N] == w.state(1, 0)
    assert ns.dtype == np.int32 and ns.shape == (15, 4)


def test_goal_distance_is_bfs():
    w = GridWorld.from_ascii(MAP)
    d = w.goal_distance.reshape(3, 5)
    assert d[0, 4] == 0 and d[0, 0] == 4 and d[2, 0] == 6 and d[1, 1] == -1


MAZE = """\
+-+-+-+
|   |G|
+ +-+ +
|     |
+-+-+-+
"""


def test_thin_walls_block_exactly_the_drawn_passages():
    w = GridWorld.from_maze_ascii(MAZE, name="maze.txt")
    assert (w.rows, w.cols) == (2, 3) and not w.wall.any()
    assert w.goal[0, 2]
    open_pairs = set()
    for s in range(w.n_states):
        for a in range(4):
            t = int(w.next_state[s, a])
            if t != s:
                open_pairs.add(frozenset((s, t)))
    expected = {
        frozenset((0, 1)),  # (0,0)-(0,1) open
        frozenset((0, 3)),  # (0,0)-(1,0) open
        frozenset((3, 4)),
        frozenset((4, 5)),
        frozenset((2, 5)),  # (0,2)-(1,2) open
    }
    assert open_pairs == expected  # (0,1)|(0,2), (0,1)/(1,1) are drawn walls
    assert w.goal_distance[w.state(0, 0)] == 4  # down, east, east, up


def test_maze_round_trip_and_padding_of_stripped_lines():
    w = GridWorld.from_maze_ascii(MAZE)
    assert GridWorld.from_maze_ascii(w.to_maze_ascii()) == w
    stripped = "\n".join(line.rstrip() for line in MAZE.splitlines())
    assert GridWorld.from_maze_ascii(stripped) == w


def test_with_blocked_passage_is_symmetric_and_changes_paths():
    w = GridWorld.from_ascii("G...\n....\n")
    w2 = w.with_blocked_passage(0, 0, Action.E)
    assert w2.next_state[0, Action.E] == 0 and w2.next_state[1, Action.W] == 1
    assert w.next_state[0, Action.E] == 1  # the original is unchanged
    assert w2.goal_distance[1] == 3


def test_with_goals_and_with_walls():
    w = GridWorld.from_ascii(MAP)
    w2 = w.with_goals([(2, 0), (2, 4)])
    assert w2.goal_states.tolist() == [10, 14]
    assert w2.goal_distance[w.state(0, 0)] == 2
    wall = w.wall.copy()
    wall[0, 3] = True
    w3 = w.with_walls(wall)
    assert w3.next_state[w.state(0, 2), Action.E] == w.state(0, 2)
    with pytest.raises(ValueError):
        w.with_goals([(1, 1)])  # on a wall


@pytest.mark.parametrize(
    "text, line, fragment",
    [
        ("..G\n..\n", 2, "ragged"),
        ("..G\n.x.\n", 2, "unknown character 'x'"),
        ("...\n...\n", 1, "no goal"),
        ("GG\n##\n", 1, "no free non-goal"),
        ("G#.\n##.\n", 1, "no goal is reachable"),
    ],
)
def test_map_errors_name_file_and_line(text, line, fragment):
    with pytest.raises(MapError) as exc:
        GridWorld.from_ascii(text, name="bad.txt")
    assert str(exc.value).startswith(f"bad.txt:{line}: ")
    assert fragment in str(exc.value)


def test_unreachable_free_cells_only_warn_and_are_not_starts():
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        w = GridWorld.from_ascii("G.#.\n..#.\n", name="w.txt")
    msgs = [str(r.message) for r in rec if issubclass(r.category, MapWarning)]
    assert len(msgs) == 1 and "2 free cell(s)" in msgs[0]
    assert sorted(w.start_states.tolist()) == [1, 4, 5]


def test_maze_errors():
    with pytest.raises(MapError, match=r"^m:4: a maze needs an odd number"):
        GridWorld.from_maze_ascii("+-+\n|G|\n+-+\n+-+\n", name="m")
    with pytest.raises(MapError, match=r"^m:2: unexpected character 'x'"):
        GridWorld.from_maze_ascii("+-+-+\n|G x|\n+-+-+\n", name="m")


def test_load_missing_file(tmp_path):
    with pytest.raises(MapError, match="no such file"):
        GridWorld.load(tmp_path / "nope.txt")
    p = tmp_path / "ok.txt"
    p.write_text(MAP)
    assert GridWorld.load(p) == GridWorld.from_ascii(MAP)


# ---------------------------------------------------------------- parser edge cases (review of issue 3)
def test_thick_map_line_ends_bom_and_surrounding_blank_lines_are_accepted(tmp_path):
    ref = GridWorld.from_ascii(MAP)
    for text in (
        MAP.replace("\n", "\r\n"),
        MAP.replace("\n", "\r"),
        "\ufeff" + MAP,
        "\n\n" + MAP + "\n\n",
        MAP.rstrip("\n"),
    ):
        assert GridWorld.from_ascii(text) == ref
    p = tmp_path / "crlf.txt"
    p.write_bytes(("\ufeff" + MAP.replace("\n", "\r\n")).encode("utf-8"))
    assert GridWorld.load(p) == ref


@pytest.mark.parametrize(
    "text, line, fragment",
    [
        ("....G\n\n.....\n", 2, "blank line inside the map"),
        ("\n\n..G\n.x.\n", 4, "unknown character 'x' at column 2"),  # file line, not map row
        ("..G\n.\t.\n", 2, "unknown character '\\t' at column 2"),
        ("..G \n...\n", 1, "unknown character ' ' at column 4"),
    ],
)
def test_thick_map_edge_case_errors_name_the_file_line(text, line, fragment):
    with pytest.raises(MapError) as exc:
        GridWorld.from_ascii(text, name="e.txt")
    assert str(exc.value).startswith(f"e.txt:{line}: ") and fragment in str(exc.value)


def test_maze_blank_line_inside_is_an_error_not_open_passages():
    # two blank lines keep the line count odd; they used to parse as a 3 x 3 maze with a row of open passages
    text = "+-+-+-+\n|   |G|\n\n\n+ +-+ +\n|     |\n+-+-+-+\n"
    with pytest.raises(MapError, match=r"^m:3: blank line inside the maze"):
        GridWorld.from_maze_ascii(text, name="m")


def test_maze_trailing_blanks_bom_crlf_and_leading_blank_lines_are_accepted():
    ref = GridWorld.from_maze_ascii(MAZE)
    padded = "\n".join(line + "   " for line in MAZE.splitlines()) + "\n"
    for text in (padded, "\ufeff" + MAZE, MAZE.replace("\n", "\r\n"), "\n\n" + MAZE):
        assert GridWorld.from_maze_ascii(text) == ref
    with pytest.raises(MapError, match=r"^m:5: unexpected character '\\t' at column 4"):
        GridWorld.from_maze_ascii("\n" + MAZE.replace("|     |", "|  \t  |"), name="m")


def test_goal_that_no_free_cell_can_enter_warns():
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        GridWorld.from_ascii("G...\n....\n###.\n.#G#\n", name="g.txt")  # goal (3, 2) walled in
    msgs = [str(r.message) for r in rec if issubclass(r.category, MapWarning)]
    assert any("1 goal cell(s) cannot be reached" in m for m in msgs)
