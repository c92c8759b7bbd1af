"""GridSession / run_learning: HAQL (Table II) with Heuristics from Exploration, seeding, world changes."""

import numpy as np
import pytest

from haql_core.gridworld import Action, GridWorld
from haql_core.session import GridSession, LearnerParams, run_learning

ROOM = GridWorld.from_ascii(
    "...........G\n............\n..######....\n.......#....\n.......#....\n....####..##\n............\n............\n"
)


def test_haql_after_acceleration_needs_about_the_shortest_path():
    params = LearnerParams()
    res = run_learning(ROOM, "haql", params, sessions=6, episodes=60, accel_episode=30, seed=1)
    shortest = ROOM.mean_shortest_path()
    after = res.steps[:, 30:].mean()
    before = res.steps[:, :5].mean()
    # ε = 0.1 random actions cost a little over the optimum; Q-learning early on is far worse.
    assert shortest <= after < 1.35 * shortest
    assert before > 3 * shortest
    assert res.truncated_episodes == 0


def test_q_learning_improves_and_haql_beats_it_right_after_acceleration():
    p = LearnerParams()
    q = run_learning(ROOM, "q", p, 8, 15, seed=5)
    h = run_learning(ROOM, "haql", p, 8, 15, accel_episode=10, seed=5)
    assert np.array_equal(q.steps[:, :9], h.steps[:, :9])  # identical before acceleration (same seeds)
    assert h.steps[:, 9:].mean() < 0.5 * q.steps[:, 9:].mean()


def test_same_seed_same_numbers_sibling_seeds_differ():
    p = LearnerParams()
    a = run_learning(ROOM, "sarsa", p, 3, 5, seed=11)
    b = run_learning(ROOM, "sarsa", p, 3, 5, seed=11)
    c = run_learning(ROOM, "sarsa", p, 3, 5, seed=12)
    assert np.array_equal(a.steps, b.steps)
    assert not np.array_equal(a.steps, c.steps)
    assert len({tuple(r) for r in a.steps}) == 3  # sessions are independent streams


def test_structure_records_every_move():
    s = GridSession(ROOM, "q", LearnerParams(), seed=0)
    steps = s.run_episodes(3)
    st = s.structure
    assert st.tried.sum() == steps.sum() == s.env_steps
    assert st.visits.sum() == steps.sum() + 3  # starts + one per move
    assert st.visits[ROOM.wall.ravel()].sum() == 0
    # a failed move is exactly a move whose successor is the same cell
    ns = ROOM.next_state
    stays = ns == np.arange(ROOM.n_states)[:, None]
    assert np.array_equal(st.failed, np.where(stays, st.tried, 0))


def test_set_world_keeps_learning_and_goal_move():
    s = GridSession(ROOM, "haql", LearnerParams(), seed=2)
    s.run_episodes(20)
    q_before = s.Q.copy()
    moved = ROOM.with_goals([(7, 0)])
    s.set_world(moved)
    assert np.array_equal(s.Q, q_before)
    s.run_episodes(5)
    hp = s.build_heuristic()
    assert hp.goal_states.tolist() == [ROOM.state(7, 0)]
    after = s.run_episodes(30)
    assert after[10:].mean() < 1.35 * moved.mean_shortest_path()
    with pytest.raises(ValueError):
        s.set_world(GridWorld.from_ascii("G.\n..\n"))


def test_blocked_passage_after_heuristic_is_overcome():
    w = GridWorld.from_ascii("G....\n.....\n")
    s = GridSession(w, "haql", LearnerParams(max_steps_per_episode=5000), seed=4)
    s.run_episodes(20)
    s.build_heuristic()
    # block the whole first column's link to the goal from the east: the heuristic now points into a wall
    s.set_world(w.with_blocked_passage(0, 0, Action.E))
    steps = s.run_episodes(200)
    assert s.truncated_episodes == 0
    assert steps[-50:].mean() < 2 * s.world.mean_shortest_path() + 1


def test_build_heuristic_only_for_heuristic_learners():
    with pytest.raises(ValueError, match="only for haql/hasarsa"):
        GridSession(ROOM, "q", LearnerParams(), 0).build_heuristic()


def test_truncation_is_counted():
    s = GridSession(ROOM, "q", LearnerParams(max_steps_per_episode=3), seed=0)
    steps = s.run_episodes(10)
    assert steps.max() <= 3 and s.truncated_episodes > 0
    before = s.truncated_episodes
    results = [s.run_episode() for _ in range(10)]
    assert s.truncated_episodes - before == sum(r.truncated for r in results)
    assert all(r.steps == 3 for r in results if r.truncated)


@pytest.mark.parametrize(
    "kw",
    [
        dict(epsilon=1.5),
        dict(epsilon=-0.1),
        dict(gamma=1.0),
        dict(alpha=0.0),
        dict(max_steps_per_episode=-1),
        dict(heuristic_update="x"),
    ],
)
def test_bad_params_rejected(kw):
    with pytest.raises(ValueError, match=next(iter(kw))):
        LearnerParams(**kw)


def test_bad_counts_rejected():
    with pytest.raises(ValueError):
        GridSession(ROOM, "q", LearnerParams(), 0).run_episodes(-1)
    with pytest.raises(ValueError):
        run_learning(ROOM, "q", LearnerParams(), 1, -3)
    with pytest.raises(ValueError):
        GridSession(ROOM, "dqn", LearnerParams(), 0)


def test_discovered_goals_and_rebuild_with_a_new_goal():
    w = ROOM.with_goals([(0, 11), (7, 0)])
    s = GridSession(w, "haql", LearnerParams(max_steps_per_episode=2000), seed=9)
    s.run_episodes(1)
    found = s.discovered_goals()
    assert len(found) == 1 and found[0] in w.goal_states
    hp = s.build_heuristic(goals=found)
    assert hp.goal_states.tolist() == found.tolist()
    while len(s.discovered_goals()) < 2:  # start cells are random, the other goal is found eventually
        s.run_episodes(1)
        assert s.episodes < 500
    hp2 = s.build_heuristic(goals=s.discovered_goals())
    assert set(hp2.goal_states) == set(w.goal_states)


def test_world_without_reachable_goal_is_refused_not_run():
    s = GridSession(ROOM, "q", LearnerParams(), seed=0)
    s.set_world(ROOM.with_goals(np.zeros(ROOM.n_states, bool)))
    with pytest.raises(ValueError, match="no start cell can reach a goal"):
        s.run_episodes(1)


# ---------------------------------------------------------------- review of issue 3: only *known* goals
TWO_GOALS = GridWorld.from_ascii("G..........\n...........\n...........\n..........G\n")


def test_default_heuristic_uses_only_goals_reached_so_far():
    s = GridSession(TWO_GOALS, "haql", LearnerParams(), seed=3)
    s.run_episodes(1)  # every episode ends in exactly one goal
    found = s.discovered_goals()
    assert len(found) == 1
    hp = s.build_heuristic()
    # the goal never reached is unknown to the learner (Sec. 4.2): it must not be a source of π^H
    assert hp.goal_states.tolist() == found.tolist()
    other = int(np.setdiff1d(TWO_GOALS.goal_states, found)[0])
    assert hp.iteration[other] != 0


def test_heuristic_before_any_goal_is_reached_is_empty_not_an_error():
    for seed in range(50):  # a start not next to a goal: the single capped step cannot reach one
        s = GridSession(TWO_GOALS, "haql", LearnerParams(max_steps_per_episode=1), seed=seed)
        s.run_episodes(1)
        if not s.discovered_goals().size:
            break
    assert s.discovered_goals().size == 0 and s.last_truncated[0]
    hp = s.build_heuristic()
    assert (hp.policy == -1).all() and not s.H.any() and hp.goal_states.size == 0


def test_heuristic_is_rebuilt_when_a_new_goal_is_reached():
    s = GridSession(TWO_GOALS, "haql", LearnerParams(), seed=5)
    s.run_episodes(1)
    first = s.build_heuristic()
    assert not s.rebuild_heuristic_if_new_goal()  # nothing new yet
    while len(s.discovered_goals()) < 2:
        s.run_episodes(1)
        assert s.episodes < 200
    assert s.has_undiscovered_goals() is False
    assert s.rebuild_heuristic_if_new_goal()
    assert set(s.heuristic.goal_states) == set(TWO_GOALS.goal_states) != set(first.goal_states)


def test_run_learning_multi_goal_is_deterministic_and_single_goal_unchanged_by_rebuild_logic():
    p = LearnerParams()
    a = run_learning(TWO_GOALS, "haql", p, 3, 20, accel_episode=2, seed=8)
    b = run_learning(TWO_GOALS, "haql", p, 3, 20, accel_episode=2, seed=8)
    assert np.array_equal(a.steps, b.steps)
    # single goal: one block of episodes after acceleration, exactly as a manual session
    r = run_learning(ROOM, "haql", p, 1, 25, accel_episode=10, seed=4)
    from haql_core.session import session_seeds

    s = GridSession(ROOM, "haql", p, session_seeds(4, 1)[0])
    manual = list(s.run_episodes(9))
    s.build_heuristic()
    manual += list(s.run_episodes(16))
    assert r.steps[0].tolist() == manual


def test_cell_that_becomes_a_goal_counts_only_once_reached_after_the_change():
    s = GridSession(ROOM, "haql", LearnerParams(), seed=2)
    s.run_episodes(30)
    corner = ROOM.state(7, 0)
    assert s.structure.visits[corner] > 0  # visited as a free cell
    s.set_world(ROOM.with_goals([(7, 0)]))
    assert s.discovered_goals().size == 0
    s.run_episodes(1)
    assert s.discovered_goals().tolist() == [corner]


@pytest.mark.parametrize("kw", [dict(alpha=1.5), dict(max_steps_per_episode=2.5)])
def test_more_nonsense_params_rejected(kw):
    with pytest.raises(ValueError, match=next(iter(kw))):
        LearnerParams(**kw)
