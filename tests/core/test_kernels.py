"""The compiled kernel and the readable per-step classes implement the same semantics (identical streams)."""

import numpy as np
import pytest

from haql_core import kernels
from haql_core.agents import StepwiseGridRunner, TabularAgent
from haql_core.gridworld import GridWorld
from haql_core.rng import XorShift64Star, rng_state_from_seed
from haql_core.session import GridSession, LearnerParams

WORLD = GridWorld.from_ascii("........G\n.###.#...\n...#.#.#.\n.#...#.#.\n.#.###...\n.........\n")


def test_rng_streams_identical():
    a = rng_state_from_seed(123)
    b = a.copy()
    py = XorShift64Star(b)
    for _ in range(100):
        assert int(kernels.next_u64(a)) == py.next_u64()
    assert a[0] == b[0]
    assert rng_state_from_seed(1)[0] != rng_state_from_seed(2)[0]


def _reference(world, algo, params, seed, n_pre, n_post, heuristic_from=None):
    """Run the per-step classes: n_pre episodes, optional heuristic, n_post episodes."""
    agent = TabularAgent(world.n_states, algo, params, XorShift64Star(rng_state_from_seed(seed)))
    runner = StepwiseGridRunner(world, agent)
    lengths, paths = [], []
    for i in range(n_pre + n_post):
        if i == n_pre and heuristic_from is not None:
            agent.set_heuristic(heuristic_from(runner))
        path, trunc = runner.run_episode()
        lengths.append(len(path) - 1)
        paths.append(path)
    return agent, runner, lengths


@pytest.mark.parametrize(
    "algo, update",
    [
        ("q", "once"),
        ("sarsa", "once"),
        ("haql", "once"),
        ("hasarsa", "once"),
        ("haql", "every_step"),
        ("hasarsa", "every_step"),
    ],
)
def test_kernel_equals_reference(algo, update):
    params = LearnerParams(heuristic_update=update, max_steps_per_episode=400)
    sess = GridSession(WORLD, algo, params, seed=7)
    k_steps = list(sess.run_episodes(6))
    if sess.uses_heuristic:
        hp = sess.build_heuristic()
    k_steps += list(sess.run_episodes(8))

    def from_structure(runner):
        from haql_core.heuristic import heuristic_backpropagation

        return heuristic_backpropagation(runner.structure, WORLD.goal_states).policy

    agent, runner, r_steps = _reference(WORLD, algo, params, 7, 6, 8, from_structure if sess.uses_heuristic else None)
    assert k_steps == r_steps
    np.testing.assert_array_equal(sess.Q, agent.Q)  # bit-identical
    np.testing.assert_array_equal(sess.H, agent.H)
    assert sess.rng_state[0] == agent.rng.state[0]
    np.testing.assert_array_equal(sess.structure.visits, runner.structure.visits)
    np.testing.assert_array_equal(sess.structure.tried, runner.structure.tried)
    np.testing.assert_array_equal(sess.structure.failed, runner.structure.failed)
    if sess.uses_heuristic:
        assert np.array_equal(hp.policy, agent.policy)


def test_kernel_truncation_matches_reference_and_is_counted():
    params = LearnerParams(max_steps_per_episode=5, epsilon=1.0)
    sess = GridSession(WORLD, "q", params, seed=3)
    steps = sess.run_episodes(20)
    assert steps.max() == 5 and 0 < sess.truncated_episodes <= int((steps == 5).sum())
    agent = TabularAgent(WORLD.n_states, "q", params, XorShift64Star(rng_state_from_seed(3)))
    runner = StepwiseGridRunner(WORLD, agent)
    ref = [runner.run_episode() for _ in range(20)]
    assert [len(p) - 1 for p, _ in ref] == steps.tolist()
    assert sum(t for _, t in ref) == sess.truncated_episodes


def test_reference_agent_generic_hal_rule_product():
    """With ⋈ = product the heuristic multiplies Q (Eq. 8): a zero H row makes all actions tie."""
    params = LearnerParams(epsilon=0.0)
    agent = TabularAgent(4, "haql", params, 0, xi=2.0, beta=1.0, combine="product")
    agent.Q[0] = [1.0, 2.0, 3.0, 4.0]
    agent.H[0] = [1.0, 1.0, 1.0, 0.1]
    assert agent.select_action(0) == 2  # 3*2 = 6 beats 4*0.2 = 0.8
    sum_agent = TabularAgent(4, "haql", params, 0)
    sum_agent.Q[0], sum_agent.H[0] = agent.Q[0], agent.H[0]
    assert sum_agent.select_action(0) == 3  # 4 + 0.1 wins under Eq. (10)


def test_kernel_equals_reference_on_a_maze_that_changes():
    maze = GridWorld.from_maze_ascii("+-+-+-+-+\n|     | |\n+ +-+ + +\n|   |   |\n+-+ + +-+\n|G      |\n+-+-+-+-+\n")
    changed = maze.with_blocked_passage(2, 1, 2)  # close (2,1)-(2,2)
    params = LearnerParams()
    sess = GridSession(maze, "haql", params, seed=21)
    k = list(sess.run_episodes(5))
    sess.build_heuristic()
    sess.set_world(changed)
    k += list(sess.run_episodes(10))
    agent = TabularAgent(maze.n_states, "haql", params, XorShift64Star(rng_state_from_seed(21)))
    runner = StepwiseGridRunner(maze, agent)
    r = [len(runner.run_episode()[0]) - 1 for _ in range(5)]
    from haql_core.heuristic import heuristic_backpropagation

    agent.set_heuristic(heuristic_backpropagation(runner.structure, maze.goal_states).policy)
    runner.world = changed
    r += [len(runner.run_episode()[0]) - 1 for _ in range(10)]
    assert k == r
    np.testing.assert_array_equal(sess.Q, agent.Q)


# ---------------------------------------------------------------- review of issue 3: Eq. (10) in the kernel
def test_kernel_selects_by_eq10_with_the_figure_1_heuristic():
    """Q(s,·) = [1.0, 1.1, 1.2, 0.9], π^H(s) = a1, η = 0.01 (Fig. 1): HAQL takes a1, Q-learning a3."""
    from haql_core.heuristic import heuristic_values

    w = GridWorld.from_ascii("G\n.\n")  # one start state, s = 1
    chosen = {}
    for algo in ("q", "haql"):
        sess = GridSession(w, algo, LearnerParams(epsilon=0.0, max_steps_per_episode=1), seed=0)
        sess.Q[1] = [1.0, 1.1, 1.2, 0.9]
        sess.policy[1] = 0
        if algo == "haql":
            sess.H[:] = heuristic_values(sess.Q, sess.policy, eta=0.01)
            assert sess.H[1, 0] == pytest.approx(0.21)
        sess.run_episodes(1)
        chosen[algo] = int(np.flatnonzero(sess.structure.tried[1])[0])
    assert chosen == {"q": 2, "haql": 0}


def test_kernel_breaks_greedy_ties_uniformly():
    """With ε = 0 and Q = 0 all four actions tie: the first step must be uniform over N, S, E, W."""
    w = GridWorld.from_ascii("G....\n.....\n.....\n")
    counts = np.zeros(4, dtype=np.int64)
    params = LearnerParams(epsilon=0.0, max_steps_per_episode=1)
    for seed in range(400):
        sess = GridSession(w, "q", params, seed=seed)
        sess.run_episodes(1)
        counts += sess.structure.tried.sum(axis=0)
    assert counts.sum() == 400 and counts.min() > 60  # ~100 each; "first max" would give [400, 0, 0, 0]


def test_exploration_rate_is_epsilon():
    """The exploration test of Eq. (10): random action with probability ε (= 1 - p)."""
    py = XorShift64Star(rng_state_from_seed(5))
    n = 40_000
    rate = sum(py.explore(0.1) for _ in range(n)) / n
    assert abs(rate - 0.1) < 0.006
    assert not any(py.explore(0.0) for _ in range(1000))
    assert all(py.explore(1.0) for _ in range(1000))


def test_update_rules_q_sarsa_and_terminal():
    """Eq. (4) bootstraps max_a' Q(s', a'), Eq. (5) Q(s', a'); entering a goal bootstraps nothing."""
    p = LearnerParams(alpha=0.5, gamma=0.9)
    for algo, expected in (("q", 0.5 * (-1 + 0.9 * 5.0)), ("sarsa", 0.5 * (-1 + 0.9 * 2.0))):
        ag = TabularAgent(3, algo, p, 0)
        ag.Q[1] = [2.0, 5.0, 0.0, 0.0]
        ag.update(0, 3, -1.0, 1, False, a2=0)
        assert ag.Q[0, 3] == pytest.approx(expected)
        ag.Q[2] = [100.0] * 4  # a goal's values must not leak into the target
        ag.update(0, 2, 10.0, 2, True)
        assert ag.Q[0, 2] == pytest.approx(5.0)


def test_heuristic_is_kept_once_and_recomputed_every_step():
    """Sec. 6.2: H of Eq. (12) is computed once at acceleration and kept; "every_step" follows Table II."""
    for update in ("once", "every_step"):
        sess = GridSession(WORLD, "haql", LearnerParams(heuristic_update=update), seed=3)
        sess.run_episodes(9)
        sess.build_heuristic()
        H0 = sess.H.copy()
        assert (H0 > 0).sum() == (sess.policy >= 0).sum()  # one positive entry per state with π^H
        sess.run_episodes(20)
        assert np.array_equal(sess.H, H0) == (update == "once")
