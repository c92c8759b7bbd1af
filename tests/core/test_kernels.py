"""The compiled kernel and the readable per-step classes implement the same semantics (identical streams)."""

import numpy as np
import pytest

from haql_core import kernels
from haql_core.agents import StepwiseGridRunner, TabularAgent
from haql_core.gridworld import GridWorld
from haql_core.rng import XorShift64Star, rng_state_from_seed
from haql_core.session import GridSession, LearnerParams

WORLD = GridWorld.from_ascii(
    "........G\n.###.#...\n...#.#.#.\n.#...#.#.\n.#.###...\n.........\n"
)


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
    agent = TabularAgent(
        world.n_states, algo, params, XorShift64Star(rng_state_from_seed(seed))
    )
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

    agent, runner, r_steps = _reference(
        WORLD, algo, params, 7, 6, 8, from_structure if sess.uses_heuristic else None
    )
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
    agent = TabularAgent(
        WORLD.n_states, "q", params, XorShift64Star(rng_state_from_seed(3))
    )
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
    maze = GridWorld.from_maze_ascii(
        "+-+-+-+-+\n|     | |\n+ +-+ + +\n|   |   |\n+-+ + +-+\n|G      |\n+-+-+-+-+\n"
    )
    changed = maze.with_blocked_passage(2, 1, 2)  # close (2,1)-(2,2)
    params = LearnerParams()
    sess = GridSession(maze, "haql", params, seed=21)
    k = list(sess.run_episodes(5))
    sess.build_heuristic()
    sess.set_world(changed)
    k += list(sess.run_episodes(10))
    agent = TabularAgent(
        maze.n_states, "haql", params, XorShift64Star(rng_state_from_seed(21))
    )
    runner = StepwiseGridRunner(maze, agent)
    r = [len(runner.run_episode()[0]) - 1 for _ in range(5)]
    from haql_core.heuristic import heuristic_backpropagation

    agent.set_heuristic(
        heuristic_backpropagation(runner.structure, maze.goal_states).policy
    )
    runner.world = changed
    r += [len(runner.run_episode()[0]) - 1 for _ in range(10)]
    assert k == r
    np.testing.assert_array_equal(sess.Q, agent.Q)
