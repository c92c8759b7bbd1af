"""Policy iteration and value iteration with all equally good actions (Sec. 6, Fig. 4)."""

import numpy as np

from haql_core.dp import policy_iteration, value_iteration
from haql_core.gridworld import GridWorld
from haql_core.heuristic import heuristic_backpropagation

W = GridWorld.from_ascii("......G\n.###...\n...#.#.\n.#.....\n")


def test_policy_iteration_equals_value_iteration_and_bfs_action_sets():
    pi = policy_iteration(W)
    vi = value_iteration(W)
    np.testing.assert_allclose(pi.values, vi.values, atol=1e-6)
    assert np.array_equal(pi.best_actions, vi.best_actions)
    # deterministic shortest path: optimal actions are exactly those that reduce the goal distance
    hp = heuristic_backpropagation(W, W.goal_states)
    assert np.array_equal(pi.best_actions, hp.actions)
    assert (pi.best_actions.sum(axis=1) >= 2).any()  # double arrows exist
    assert pi.iterations >= 2


def test_values_match_closed_form():
    pi = policy_iteration(W, gamma=0.9, goal_reward=10.0, step_reward=-1.0)
    d = W.goal_distance
    s = W.state(3, 0)
    k = d[s]
    # k-1 steps of -1 then +10: V = -sum_{t<k-1} γ^t + 10 γ^(k-1)
    expected = -sum(0.9**t for t in range(k - 1)) + 10 * 0.9 ** (k - 1)
    assert abs(pi.values[s] - expected) < 1e-9
    assert pi.policy[W.goal_states[0]] == -1


def test_policy_iteration_on_the_packaged_25x25_map():
    from haql_core.gridworld import packaged_map

    w = GridWorld.load(packaged_map("room25.txt"))
    pi = policy_iteration(w)
    assert pi.best_actions[w.start_states].any(axis=1).all()
    assert pi.iterations > 1 and np.isfinite(pi.values).all()
    # Fig. 4: every equally good action, i.e. exactly the moves that shorten the distance to the goal
    hp = heuristic_backpropagation(w, w.goal_states)
    assert np.array_equal(pi.best_actions, hp.actions)
    assert np.array_equal(value_iteration(w).best_actions, hp.actions)
