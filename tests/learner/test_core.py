"""ROS-free tests of the robot learner core (state, structure, heuristic, learner, session)."""

import math
import subprocess
import sys

import numpy as np
import pytest
from haql_core.robot import MacroAction
from haql_learner.core.environment import IdealizedRobot
from haql_learner.core.heuristic import (
    NO_ACTION,
    RobotHeuristic,
    build_robot_heuristic,
    heuristic_backpropagation_cells_weighted,
)
from haql_learner.core.learner import (
    LearnerConfig,
    TabularLearner,
    heuristic_values,
    q_update,
    select_action,
)
from haql_learner.core.session import run_session
from haql_learner.core.state import GoalRegion, StateSpace, StateSpaceConfig
from haql_learner.core.structure import DIAGONAL_OFFSETS, DIRECTION_OFFSETS, StructureFromExploration, diagonal_passable


def test_sectors_centred_on_cardinal_directions():
    sp = StateSpace()
    w = 2 * math.pi / 16
    assert sp.sector(0.0) == 0 and sp.sector(math.pi / 2) == 4 and sp.sector(math.pi) == 8
    assert sp.sector(-math.pi / 2) == 12
    assert sp.sector(w / 2 - 1e-9) == 0 and sp.sector(w / 2 + 1e-9) == 1
    assert sp.sector(-w / 2 + 1e-9) == 0 and sp.sector(-w / 2 - 1e-9) == 15
    assert sp.sector_centre(4) == pytest.approx(math.pi / 2)
    sp0 = StateSpace(StateSpaceConfig(sector_offset=0.0))
    assert sp0.sector(1e-9) == 0 and sp0.sector(-1e-9) == 15


def test_state_index_roundtrip_and_clamping():
    sp = StateSpace()
    assert sp.n_states == 6400
    s = sp.state(9.6, 0.3, math.pi / 2)
    cell, k = sp.decode(s)
    assert cell == 0 * 20 + 19 and k == 4
    assert sp.cell_xy(-0.1, 10.2) == (0, 19)
    assert sp.cell_centre(cell) == pytest.approx((9.75, 0.25))


def test_goal_region_meets_four_cells_and_is_closed():
    sp = StateSpace()
    g = GoalRegion()
    assert sorted(g.cells(sp)) == sorted([18 * 20 + 18, 18 * 20 + 19, 19 * 20 + 18, 19 * 20 + 19])
    assert g.contains(9.25, 9.75) and g.contains(9.5, 9.5)
    assert not g.contains(9.24, 9.5) and not g.contains(9.5, 9.76)


def test_structure_records_moves_and_failures():
    st = StructureFromExploration(StateSpace())
    st.start_episode(0.25, 0.25)
    st.observe(0.75, 0.25, 0.0, 1, False)  # east move
    st.observe(0.80, 0.30, 0.0, 1, True)  # bumped going east, same cell
    st.observe(0.80, 0.30, 0.0, 0, False)  # turn: no record
    assert st.visits[0, 0] == 1 and st.visits[0, 1] == 3
    assert st.moves[0, 0, 0] == 1 and st.moves.sum() == 1
    assert st.failures[0, 1, 0] == 1 and st.failures.sum() == 1
    p = st.passable(1)
    assert p[0, 0, 0] and p[0, 1, 2] and p.sum() == 2  # symmetric, one edge


def test_a_move_across_a_cell_corner_is_recorded_through_the_cell_it_passes():
    st = StructureFromExploration(StateSpace())
    st.start_episode(0.45, 0.20)
    st.observe(0.70, 0.60)  # crosses x = 0.5 first (t = 0.2), then y = 0.5: via cell (1, 0)
    assert st.moves[0, 0, 0] == 1 and st.moves[0, 1, 1] == 1 and st.moves.sum() == 2
    st.start_episode(0.20, 0.45)
    st.observe(0.60, 0.70)  # crosses y = 0.5 first: via cell (0, 1)
    assert st.moves[0, 0, 1] == 1 and st.moves[1, 0, 0] == 1 and st.moves.sum() == 4
    assert st.visits[0, 1] == 0 and st.visits[1, 0] == 0  # the corner cells were crossed, not observed
    st.start_episode(0.25, 0.25)
    st.observe(1.25, 1.25)  # two cells away (a localization jump): no move
    assert st.moves.sum() == 4


def _heuristic_with_direction(direction_deg):
    sp = StateSpace(StateSpaceConfig(cells_x=2, cells_y=1))
    d = np.array([[math.radians(direction_deg), np.nan]])
    return RobotHeuristic(
        space=sp, direction=d, iteration=np.array([[1, -1]]), sketch=np.ones((1, 2), bool), goal_cells=[1]
    )


def test_heuristic_rule_turns_towards_direction_then_ahead():
    h = _heuristic_with_direction(0.0)  # cell 0 points east
    assert h.action(0 * 16 + 0) == MacroAction.AHEAD
    assert h.action(0 * 16 + 2) == MacroAction.TURN_RIGHT  # heading 45 deg -> turn clockwise
    assert h.action(0 * 16 + 14) == MacroAction.TURN_LEFT  # heading -45 deg -> anticlockwise
    assert h.action(1 * 16 + 0) == NO_ACTION  # undefined cell
    hn = _heuristic_with_direction(90.0)
    assert hn.action(4) == MacroAction.AHEAD and hn.action(0) == MacroAction.TURN_LEFT
    assert set(np.unique(h.policy[:16])) <= {0, 2, 3}  # BACK is never the heuristic


def test_heuristic_rule_for_diagonal_directions():
    for deg, sector in ((45, 2), (135, 6), (-135, 10), (-45, 14)):
        h = _heuristic_with_direction(deg)
        assert h.action(sector) == MacroAction.AHEAD  # a diagonal is a sector centre
        assert h.action((sector - 2) % 16) == MacroAction.TURN_LEFT  # 45 deg to the right of it
        assert h.action((sector + 2) % 16) == MacroAction.TURN_RIGHT
        assert h.action((sector + 8) % 16) in (MacroAction.TURN_LEFT, MacroAction.TURN_RIGHT)


def _passable_grid(free: np.ndarray) -> np.ndarray:
    """4-connected symmetric edges between free cells of a bool[ny, nx] grid."""
    ny, nx = free.shape
    out = np.zeros((ny, nx, 4), dtype=bool)
    for d, (dx, dy) in enumerate(DIRECTION_OFFSETS):
        for iy in range(ny):
            for ix in range(nx):
                jx, jy = ix + dx, iy + dy
                out[iy, ix, d] = 0 <= jx < nx and 0 <= jy < ny and free[iy, ix] and free[jy, jx]
    return out


def test_eight_connected_backprop_never_cuts_a_wall_corner():
    rng = np.random.default_rng(5)
    used = 0
    for _ in range(20):
        free = rng.random((8, 9)) > 0.25
        free[7, 8] = True
        passable = _passable_grid(free)
        diag = diagonal_passable(passable)
        move, it = heuristic_backpropagation_cells_weighted(passable, [7 * 9 + 8], 9, connectivity=8)
        for iy, ix in zip(*np.nonzero(move >= 4)):
            dx, dy = DIAGONAL_OFFSETS[move[iy, ix] - 4]
            used += 1
            assert diag[iy, ix, move[iy, ix] - 4]
            assert free[iy, ix + dx] and free[iy + dy, ix] and free[iy + dy, ix + dx]  # both side cells
        four, _ = heuristic_backpropagation_cells_weighted(passable, [7 * 9 + 8], 9, connectivity=4)
        assert np.array_equal(four >= 0, move >= 0)  # the same cells reach the goal
        assert np.all(four < 4)
    assert used > 100
    # an open 5 x 5 grid: the corner opposite the goal goes straight along the diagonal (4 moves, cost 4 sqrt 2)
    move, it = heuristic_backpropagation_cells_weighted(_passable_grid(np.ones((5, 5), bool)), [24], 5)
    assert move[0, 0] == 4 and it[0, 0] == 4


def test_wall_tie_break_prefers_cells_without_bump_records():
    sp = StateSpace(StateSpaceConfig(cells_x=3, cells_y=3))
    st = StructureFromExploration(sp)
    st.visits[:] = 5
    p = _passable_grid(np.ones((3, 3), bool))
    st.moves[:] = 5 * p  # five moves recorded over every passable edge
    goal = GoalRegion(1.0, 1.5, 1.0, 1.5)  # the cell (2, 2) only
    order = build_robot_heuristic(st, goal, 1, connectivity=8, tie_break="order")
    st.failures[1, 1, 0] = 3  # bumps in the centre cell (1, 1), fewer than its moves
    wall = build_robot_heuristic(st, goal, 1, connectivity=8, tie_break="wall")
    # from (1, 0): N to (1, 1) then NE, or NE to (2, 1) then N: both 1 + sqrt 2
    assert order.direction[0, 1] == pytest.approx(math.pi / 2)  # N first in the fixed order
    assert wall.direction[0, 1] == pytest.approx(math.pi / 4)  # away from the bumped centre
    assert build_robot_heuristic(st, goal, 1, connectivity=4, tie_break="order").defined_cells == 9


def _explore(walls, episodes=3, steps=4000, seed=0):
    rng = np.random.default_rng(seed)
    env = IdealizedRobot(rng, walls=walls)
    sp = StateSpace()
    st = StructureFromExploration(sp)
    for _ in range(episodes):
        o = env.reset()
        st.start_episode(*o.estimate[:2])
        for _ in range(steps):
            a = int(rng.integers(4))
            th = o.estimate[2]
            o = env.step(a)
            st.observe(o.estimate[0], o.estimate[1], th, 1 if a == 0 else -1 if a == 1 else 0, o.bumped)
    return sp, st


def test_heuristic_does_not_cross_a_thin_wall():
    wall = (0.0, 4.95, 8.0, 5.05)  # thin wall on the y = 5 cell border, gap at x > 8
    sp, st = _explore([wall], episodes=8, steps=8000)
    both = (st.visits[9, :15] > 0) & (st.visits[10, :15] > 0)
    assert both.sum() >= 8  # both sides of the wall visited in most columns
    h = build_robot_heuristic(st, GoalRegion(), visit_threshold=1)
    assert h.defined_cells > 300
    below = h.direction[9, :15][both]  # cells just below the wall, far from the gap
    assert np.all(np.isfinite(below))
    assert not np.any(np.isclose(below, math.pi / 2))  # never "north" into the wall
    assert np.all(h.iteration[9, :15][both] > h.iteration[10, :15][both])  # the way round is longer
    for g in GoalRegion().cells(sp):
        assert h.iteration.flat[g] == 0


def test_heuristic_empty_when_goal_not_reached():
    sp = StateSpace()
    st = StructureFromExploration(sp)
    st.start_episode(0.25, 0.25)
    st.observe(0.75, 0.25, 0.0, 1, False)
    h = build_robot_heuristic(st, GoalRegion(), visit_threshold=1)
    assert h.defined_cells == 4  # only the goal cells themselves


def test_q_update_and_eq12_margin():
    q = np.zeros((2, 4))
    td = q_update(q, 0, 1, -10.0, 1, False, 0.1, 0.99)
    assert td == -10.0 and q[0, 1] == pytest.approx(-1.0)
    q[1] = [5.0, 1.0, 0.0, 0.0]
    q_update(q, 0, 2, -10.0, 1, False, 0.1, 0.99)
    assert q[0, 2] == pytest.approx(0.1 * (-10 + 0.99 * 5))
    q_update(q, 0, 3, 1000.0, 1, True, 0.1, 0.99)
    assert q[0, 3] == pytest.approx(100.0)
    h = heuristic_values(np.array([[1.0, 1.1, 1.2, 0.9]]), np.array([0]), 0.01)
    assert h[0] == pytest.approx([0.21, 0, 0, 0])  # Fig. 1 example


def test_select_action_follows_heuristic_when_greedy():
    rng = np.random.default_rng(0)
    q = np.array([0.0, 3.0, 1.0, 2.0])
    h = heuristic_values(q[None], np.array([2]), 5.0)[0]
    assert all(select_action(q, h, 0.0, rng) == (2, False) for _ in range(20))
    assert all(select_action(q, None, 0.0, rng)[0] == 1 for _ in range(20))
    picks = {select_action(q, None, 1.0, rng) for _ in range(200)}
    assert {a for a, _ in picks} == {0, 1, 2, 3} and all(e for _, e in picks)


def test_config_validation():
    with pytest.raises(ValueError, match="algorithm"):
        LearnerConfig(algorithm="sarsa")
    with pytest.raises(ValueError, match="unknown learner parameter"):
        LearnerConfig.from_dict({"alhpa": 0.1})


def _session(alg, seed, episodes=10, walls=(), **kw):
    ss = np.random.SeedSequence(seed).spawn(2)
    env = IdealizedRobot(np.random.default_rng(ss[0]), walls=walls)
    cfg = LearnerConfig(algorithm=alg, episodes=episodes, max_steps=30000, **kw)
    return run_session(env, cfg, np.random.default_rng(ss[1]))


def test_haql_accelerates_in_the_idealized_box():
    haql = np.array([_session("haql", s).steps for s in range(3)])
    q = np.array([_session("q", s).steps for s in range(3)])
    np.testing.assert_array_equal(haql[:, :4], q[:, :4])  # same seeds, same first episodes
    assert haql[:, 4:].mean() < 300 and q[:, 4:].mean() > 1000


def test_session_deterministic_per_seed():
    a = _session("haql", 7, episodes=5)
    b = _session("haql", 7, episodes=5)
    c = _session("haql", 8, episodes=5)
    np.testing.assert_array_equal(a.steps, b.steps)
    np.testing.assert_array_equal(a.learner.q, b.learner.q)
    assert not np.array_equal(a.steps, c.steps)


def test_checkpoint_resume_continues_the_session(tmp_path):
    ck = tmp_path / "q.npz"
    ss = np.random.SeedSequence(3).spawn(2)
    env = IdealizedRobot(np.random.default_rng(ss[0]))
    r1 = run_session(
        env, LearnerConfig(algorithm="haql", episodes=4, max_steps=30000), np.random.default_rng(ss[1]), checkpoint=ck
    )
    lr, extra, arrays = TabularLearner.load(ck)
    np.testing.assert_array_equal(lr.q, r1.learner.q)
    assert lr.h is not None and len(extra["episodes"]) == 4 and arrays["visits"].sum() == r1.visits.sum()
    r2 = run_session(
        env,
        LearnerConfig(algorithm="haql", episodes=6, max_steps=30000),
        np.random.default_rng(99),
        checkpoint=ck,
        resume=True,
    )
    assert len(r2.episodes) == 6 and r2.steps[:4].tolist() == r1.steps.tolist()
    assert r2.episodes[4].heuristic_active and r2.visits.sum() > r1.visits.sum()


def test_cores_import_without_rclpy():
    code = (
        "import sys; sys.modules['rclpy'] = None\n"
        "import haql_learner.core.session, haql_learner.core.heuristic, haql_learner.core.structure\n"
        "import haql_learner.core.learner\n"
        "import haql_learner.core.metrics\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_particles_option_below_the_kld_minimum_lowers_the_minimum():
    from haql_learner.core.simulated import particle_bounds
    from haql_learner.core.simulated import SimulatedRobot, SimulatedRobotConfig

    assert particle_bounds(10000) == {"max_particles": 10000, "min_particles": 500}
    env = SimulatedRobot(SimulatedRobotConfig(sim_seed=1, mcl_seed=2, particles=100))
    try:
        assert (env.mcl.config.min_particles, env.mcl.config.max_particles) == (100, 100)
        obs = env.reset()
        assert len(env.mcl.particles) == 100 and np.isfinite(obs.estimate).all()
    finally:
        env.close()


def test_session_branches_after_the_heuristic_is_built(tmp_path):
    """A checkpoint at the end of episode 4 (simulator streams included) continues exactly as an uninterrupted
    session, and with other heuristic settings branches from the same episodes 1-4 (scripts/robot_ablation.py)."""
    from haql_learner.core.session import robot_session_seeds
    from haql_learner.core.simulated import make_environment

    lss, sim_seed, mcl_seed = robot_session_seeds(0, 2)
    cfg = LearnerConfig(algorithm="haql", episodes=6, max_steps=5000)

    def run(config, **kw):
        env = make_environment("sim-truth", sim_seed, mcl_seed)
        try:
            return run_session(env, config, np.random.default_rng(lss), record_paths=(), **kw)
        finally:
            env.close()

    full = run(cfg)
    ck = tmp_path / "prefix.npz"
    run(LearnerConfig(algorithm="haql", episodes=4, max_steps=5000), checkpoint=ck)
    ck4 = tmp_path / "four.npz"
    ck4.write_bytes(ck.read_bytes())
    resumed = run(cfg, checkpoint=ck, resume=True)
    assert resumed.steps.tolist() == full.steps.tolist()
    assert [e.start_truth for e in resumed.episodes] == [e.start_truth for e in full.episodes]
    np.testing.assert_array_equal(resumed.learner.q, full.learner.q)
    other = run(
        LearnerConfig(
            algorithm="haql", episodes=6, max_steps=5000, heuristic_connectivity=4, heuristic_tie_break="order"
        ),
        checkpoint=ck4,
        resume=True,
    )
    assert other.steps[:4].tolist() == full.steps[:4].tolist()
    assert [e.start_truth for e in other.episodes] == [e.start_truth for e in full.episodes]  # same starts
    assert full.heuristic.defined_cells > 100
    assert not np.array_equal(other.heuristic.direction, full.heuristic.direction, equal_nan=True)


def test_heuristic_policy_unchanged_by_the_wrap_convention():
    """pi^H under haql_core.robot.wrap_angle ((-pi, pi], opposite turns right) equals the former [-pi, pi) rule
    for every direction the heuristic can hold: the move angles and atan2 towards a goal centre."""
    from haql_learner.core.heuristic import MOVE_ANGLES

    def old_policy(d, sp):
        wrap = lambda a: (np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi  # noqa: E731
        centres = np.array(
            [float(wrap(sp.sector_offset + (k + 0.5) * sp.sector_width)) for k in range(sp.config.heading_sectors)]
        )
        delta = wrap(d[:, None] - centres[None, :])
        pol = np.where(delta > 0.0, int(MacroAction.TURN_LEFT), int(MacroAction.TURN_RIGHT))
        return np.where(np.abs(delta) < sp.sector_width / 2.0 - 1e-9, int(MacroAction.AHEAD), pol).reshape(-1)

    h = np.arange(-40, 41) * 0.125
    d = set(MOVE_ANGLES) | {math.atan2(dy, dx) for dx in h for dy in h if dx or dy}
    d = np.array(sorted(d) + list(np.random.default_rng(0).uniform(-math.pi, math.pi, 2000)))
    for sectors in (4, 8, 16, 32, 64):
        for offset in (None, 0.0):
            sp = StateSpace(StateSpaceConfig(cells_x=len(d), cells_y=1, heading_sectors=sectors, sector_offset=offset))
            z = np.zeros((1, len(d)), dtype=np.int64)
            h_new = RobotHeuristic(
                space=sp, direction=d.reshape(1, -1), iteration=z, sketch=z.astype(bool), goal_cells=[]
            )
            assert np.array_equal(h_new.policy, old_policy(d, sp)), (sectors, offset)
