"""Heuristic function (Eqs. 8-12), HAL action rule and Heuristic Backpropagation (Sec. 4.2)."""

from collections import deque

import numpy as np
import pytest

from haql_core.gridworld import GridWorld
from haql_core.heuristic import (
    hal_action_values,
    hal_select_action,
    heuristic_backpropagation,
    heuristic_backpropagation_weighted,
    heuristic_values,
)
from haql_core.structure import StructureRecord

ROOM = GridWorld.from_ascii("..........\n.####.....\n....#..##.\n....#...#G\n..###...#.\n..........\n")


def test_paper_worked_example_figure_1():
    F = np.array([1.0, 1.1, 1.2, 0.9])
    H = heuristic_values(F, 0, eta=0.01)
    assert H[0] == pytest.approx(0.21) and np.all(H[1:] == 0)
    # with ⋈ = sum the desired action now wins by exactly η
    vals = hal_action_values(F, H)
    assert np.argmax(vals) == 0 and vals[0] - vals[2] == pytest.approx(0.01)


def test_heuristic_values_rows_without_policy_are_zero():
    Q = np.arange(12, dtype=float).reshape(3, 4)
    H = heuristic_values(Q, np.array([2, -1, 0]), eta=1.0)
    assert H[0].tolist() == [0, 0, 2.0, 0] and not H[1].any() and H[2].tolist() == [4.0, 0, 0, 0]


def test_hal_product_and_custom_combine():
    F = np.array([2.0, 1.0, 3.0, 0.5])
    H = np.array([1.0, 4.0, 0.5, 0.0])
    assert hal_action_values(F, H, xi=2.0, beta=2.0, combine="product").tolist() == [
        4.0,
        32.0,
        1.5,
        0.0,
    ]
    assert hal_action_values(F, H, combine=lambda f, h: f - h).tolist() == [
        1.0,
        -3.0,
        2.5,
        0.5,
    ]


def test_hal_select_action_greedy_random_and_ties():
    rng = np.random.default_rng(0)
    F = np.array([0.0, 1.0, 0.0, 0.0])
    H = np.array([2.0, 0.0, 0.0, 0.0])
    assert {hal_select_action(F, H, rng, p=1.0) for _ in range(50)} == {0}
    assert {hal_select_action(F, H, rng, p=0.0) for _ in range(200)} == {0, 1, 2, 3}
    ties = [hal_select_action(np.zeros(4), np.array([1.0, 1.0, 0, 0]), rng, p=1.0) for _ in range(200)]
    assert set(ties) == {0, 1}


def _bfs_dist(world):
    dist = np.full(world.n_states, -1)
    q = deque(world.goal_states.tolist())
    dist[list(q)] = 0
    ns = world.next_state
    while q:  # reverse BFS over predecessors
        t = q.popleft()
        for s in range(world.n_states):
            if dist[s] == -1 and world.is_free[s] and t in ns[s]:
                dist[s] = dist[t] + 1
                q.append(s)
    return dist


def test_backprop_equals_bfs_shortest_path_policy_on_known_map():
    hp = heuristic_backpropagation(ROOM, ROOM.goal_states)
    dist = _bfs_dist(ROOM)
    assert np.array_equal(hp.iteration, np.where(ROOM.is_free, dist, -1))
    for s in np.flatnonzero(dist > 0):
        good = {a for a in range(4) if dist[ROOM.next_state[s, a]] == dist[s] - 1}
        assert set(np.flatnonzero(hp.actions[s])) == good
        assert hp.policy[s] in good
    assert hp.n_iterations == dist.max()
    assert np.all(hp.policy[ROOM.goal_states] == -1)


def test_backprop_wavefront_and_many_goals():
    w = GridWorld.from_ascii("G...G\n.....\n")
    hp = heuristic_backpropagation(w, w.goal_states)
    assert hp.n_iterations == 3  # (1, 2) is 3 moves from both goals
    assert hp.up_to(1)[w.state(1, 0)] == 0 and hp.up_to(1)[w.state(0, 2)] == -1
    assert hp.up_to(2)[w.state(0, 2)] in (2, 3)


def test_backprop_uses_only_known_structure():
    rec = StructureRecord(ROOM.rows, ROOM.cols)
    g = int(ROOM.goal_states[0])
    # walk straight down column 9 to the goal at (3, 9): only these cells are known
    for r in range(0, 3):
        s = ROOM.state(r, 9)
        rec.record_visit(s)
        rec.record(s, 1, s + ROOM.cols)
    hp = heuristic_backpropagation(rec, [g])
    reached = set(np.flatnonzero(hp.iteration >= 0).tolist())
    assert reached == {g, ROOM.state(0, 9), ROOM.state(1, 9), ROOM.state(2, 9)}
    assert hp.policy[ROOM.state(0, 9)] == 1  # S


def test_backprop_rejects_no_goal():
    with pytest.raises(ValueError):
        heuristic_backpropagation(ROOM, [])


def test_backprop_on_the_packaged_room_first_iteration_has_two_states():
    """Sec. 6.1.2: "in the first image, there are only two states that lead to the final state" (upper right)."""
    from haql_core.gridworld import packaged_map

    w = GridWorld.load(packaged_map("room25.txt"))
    hp = heuristic_backpropagation(w, w.goal_states)
    first = set(np.flatnonzero(hp.iteration == 1).tolist())
    assert first == {w.state(0, 23), w.state(1, 24)}
    assert hp.policy[w.state(0, 23)] == 2 and hp.policy[w.state(1, 24)] == 0  # E and N into the goal
    # each iteration only adds predecessors of the previous wavefront
    for k in range(1, hp.n_iterations + 1):
        for s in np.flatnonzero(hp.iteration == k):
            assert hp.iteration[w.next_state[s, hp.policy[s]]] == k - 1


def test_weighted_backprop_with_unit_costs_equals_backprop():
    hp = heuristic_backpropagation(ROOM, ROOM.goal_states)
    w = heuristic_backpropagation_weighted(ROOM.next_state, np.ones(4), ROOM.goal_states, known=ROOM.is_free)
    assert np.array_equal(w.iteration, hp.iteration.astype(np.int64))
    reached = hp.iteration > 0
    assert np.all(hp.actions[np.flatnonzero(reached), w.policy[reached]])  # an equally good action
    assert np.array_equal(w.cost[reached], hp.iteration[reached].astype(float))
    assert np.all(w.policy[ROOM.goal_states] == -1) and np.all(np.isinf(w.cost[~ROOM.is_free]))


def test_weighted_backprop_prefers_the_cheaper_action_and_the_smaller_tie_key():
    # 0 -a0-> 1 -a0-> 2 (goal) costs 2; 0 -a1-> 2 costs 3: the two-step route wins
    ns = np.array([[1, 2], [2, 1], [2, 2]])
    w = heuristic_backpropagation_weighted(ns, np.array([1.0, 3.0]), [2])
    assert w.policy.tolist() == [0, 0, -1] and w.cost.tolist() == [2.0, 1.0, 0.0] and w.iteration.tolist() == [2, 1, 0]
    # two equally cheap successors 1 and 2 of state 0: the tie key decides, then the action index
    ns = np.array([[1, 2], [3, 1], [3, 2], [3, 3]])
    assert heuristic_backpropagation_weighted(ns, np.ones(2), [3]).policy[0] == 0
    key = np.array([0.0, 5.0, 1.0, 0.0])
    assert heuristic_backpropagation_weighted(ns, np.ones(2), [3], tie_key=key).policy[0] == 1
    with pytest.raises(ValueError, match="costs"):
        heuristic_backpropagation_weighted(ns, np.array([1.0, 0.0]), [3])
