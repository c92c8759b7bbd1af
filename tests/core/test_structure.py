"""Structure from Exploration (Sec. 4.1, 6.1.1): sketches from visits, blocked moves and thresholds."""

import numpy as np

from haql_core.gridworld import Action, GridWorld
from haql_core.heuristic import heuristic_backpropagation
from haql_core.session import GridSession, LearnerParams
from haql_core.structure import StructureRecord


def test_fully_explored_thick_map_sketch_equals_the_map():
    w = GridWorld.from_ascii("....G\n.##..\n.....\n")
    s = GridSession(w, "q", LearnerParams(epsilon=1.0), seed=0)
    s.run_episodes(200)
    sk = s.structure.sketch()
    assert np.array_equal(sk.known, w.is_free)
    assert np.array_equal(sk.next_state, w.next_state)


def test_thin_walls_learned_from_blocked_moves():
    maze = "+-+-+-+\n|   |G|\n+ +-+ +\n|     |\n+-+-+-+\n"
    w = GridWorld.from_maze_ascii(maze)
    s = GridSession(w, "q", LearnerParams(epsilon=1.0), seed=1)
    s.run_episodes(300)
    sk = s.structure.sketch()
    assert np.array_equal(sk.next_state, w.next_state)
    hp = heuristic_backpropagation(s.structure, w.goal_states)
    assert hp.iteration[w.state(0, 0)] == 4


def test_unvisited_cells_are_unknown_and_thresholds():
    rec = StructureRecord(1, 4)
    for _ in range(5):
        rec.record_visit(0)
        rec.record(0, Action.E, 1)
    rec.record(1, Action.E, 2)  # cell 2 visited once
    assert rec.visited().tolist() == [True, True, True, False]
    assert rec.visited(min_visits=2).tolist() == [True, True, False, False]
    assert rec.visited(min_fraction=0.3).tolist() == [True, True, False, False]
    sk = rec.sketch(min_visits=2)
    assert sk.next_state[1, Action.E] == 1  # towards an unknown cell: no transition
    assert sk.next_state[0, Action.E] == 1 and sk.next_state[1, Action.W] == 0


def test_a_mostly_failing_move_counts_as_wall():
    rec = StructureRecord(1, 2)
    rec.record_visit(0)
    rec.record_visit(1)
    for _ in range(3):
        rec.record(0, Action.E, 0)
    rec.record(0, Action.E, 1)
    sk = rec.sketch()
    assert sk.next_state[0, Action.E] == 0 and sk.next_state[1, Action.W] == 1
