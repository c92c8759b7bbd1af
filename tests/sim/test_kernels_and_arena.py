"""numba kernels vs their numpy references vs pybullet; odometry formulas; the shipped arena."""

from __future__ import annotations

import math

import numpy as np
import pytest
from haql_core.occupancy_map import load_map
from haql_sim.world import World, map_to_boxes
from scipy import ndimage

from haql_sim import arena, kernels, odometry, robot


@pytest.fixture(scope="module")
def world():
    w = World(arena.load_default_map())
    yield w
    w.close()


def _random_rays(rng, n, lo=-0.5, hi=10.5, length=5.0):
    starts = rng.uniform(lo, hi, (n, 2))
    ang = rng.uniform(-math.pi, math.pi, n)
    ends = starts + length * np.column_stack([np.cos(ang), np.sin(ang)])
    # a few axis-parallel rays exercise the parallel-slab branches
    ends[:20, 1] = starts[:20, 1]
    ends[20:40, 0] = starts[20:40, 0]
    return starts, ends


def test_ray_kernel_matches_numpy_reference_and_pybullet(world):
    starts, ends = _random_rays(np.random.default_rng(0), 600)
    fast = kernels.ray_box_fractions(starts, ends, world.boxes)
    ref = kernels.ray_box_fractions_numpy(starts, ends, world.boxes)
    assert np.allclose(fast, ref, atol=1e-12)
    z = np.full((len(starts), 1), robot.SONAR_HEIGHT)
    outside = np.array([world.clearance_at(*s) > 0.0 for s in starts])  # rays that start in free space
    bullet = world.cast_rays(np.hstack([starts, z]), np.hstack([ends, z]))
    # Bullet's ray test against box shapes is accurate to about a millimetre
    assert np.abs(fast[outside] - bullet[outside]).max() * 5.0 < 2e-3
    assert outside.sum() > 400
    assert (fast < 1).sum() > 300  # the test rays do hit walls


def test_sonar_cone_kernel_matches_reference(world):
    rng = np.random.default_rng(1)
    k = 4
    ang = (robot.SONAR_MOUNTS[:, 2:3] + np.linspace(-0.13, 0.13, k)).ravel()
    starts = np.repeat(robot.SONAR_MOUNTS[:, :2], k, axis=0)
    dirs = np.column_stack([np.cos(ang), np.sin(ang)])
    for _ in range(50):
        x, y, t = rng.uniform(0.5, 9.5), rng.uniform(0.5, 9.5), rng.uniform(-math.pi, math.pi)
        fast = kernels.sonar_cone_ranges(x, y, t, starts, dirs, k, 5.0, world.boxes)
        ref = kernels.sonar_cone_ranges_numpy(x, y, t, starts, dirs, k, 5.0, world.boxes)
        assert np.allclose(fast, ref, atol=1e-12)


def test_sonar_noise_kernel_matches_reference():
    rng = np.random.default_rng(2)
    ranges = np.concatenate([rng.uniform(0.0, 5.0, 400), np.full(100, 5.0)])
    z, u = rng.standard_normal(500), rng.random(500)
    fast = kernels.apply_sonar_noise(ranges, z, u, 0.1, 0.1, 0.1, 5.0)
    ref = kernels.apply_sonar_noise_numpy(ranges, z, u, 0.1, 0.1, 0.1, 5.0)
    assert np.array_equal(fast, ref)
    assert fast.min() >= 0.1 and fast.max() <= 5.0 and np.all(fast[400:] == 5.0)


def test_footprint_kernel_matches_reference_and_pybullet(world):
    rng = np.random.default_rng(3)
    hl, hw = robot.BODY_LENGTH / 2, robot.BODY_WIDTH / 2
    hits = 0
    for _ in range(1500):
        x, y, t = rng.uniform(0.0, 10.0), rng.uniform(0.0, 10.0), rng.uniform(-math.pi, math.pi)
        fast = kernels.footprint_hits_boxes(x, y, t, hl, hw, world.boxes)
        assert fast == kernels.footprint_hits_boxes_numpy(x, y, t, hl, hw, world.boxes)
        world.place(x, y, t)
        bullet = world.in_contact()
        if fast != bullet:  # only allowed within a hair of touching
            near_x = kernels.footprint_hits_boxes(x, y, t, hl + 1e-4, hw + 1e-4, world.boxes)
            near_in = kernels.footprint_hits_boxes(x, y, t, hl - 1e-4, hw - 1e-4, world.boxes)
            assert near_x != near_in, (x, y, t)
        hits += fast
    assert 100 < hits < 1400


def test_sweep_kernel_stops_at_contact(world):
    hl, hw = robot.BODY_LENGTH / 2, robot.BODY_WIDTH / 2
    # from x = 0.6 facing -x towards the wall face at x = 0.1: free distance = 0.6 - hl - 0.1
    s = kernels.sweep_free_fraction(0.6, 1.5, math.pi, -0.5, 0.0, 0.0, 10, 0.5, 1e-4, hl, hw, world.boxes)
    assert s * 0.5 == pytest.approx(0.6 - hl - 0.1, abs=2e-4)
    assert kernels.sweep_free_fraction(5, 5, 0.3, 0.4, 0.1, 0.0, 10, 0.5, 1e-4, hl, hw, world.boxes) == 1.0


def test_covariance_formula_matches_jacobians():
    rng = np.random.default_rng(4)
    alphas = (0.01, 0.002, 0.003, 0.001)
    for _ in range(20):
        a = rng.normal(size=(3, 3))
        cov = a @ a.T
        theta = rng.uniform(-3, 3)
        inc = (rng.normal(0, 0.3), rng.normal(0, 0.5), rng.normal(0, 0.3))
        rot1, trans, _ = inc
        h = theta + rot1
        g = np.array([[1, 0, -trans * math.sin(h)], [0, 1, trans * math.cos(h)], [0, 0, 1]])
        v = np.array([[-trans * math.sin(h), math.cos(h), 0], [trans * math.cos(h), math.sin(h), 0], [1, 0, 1]])
        m = np.diag(odometry.odometry_variances(*inc, alphas))
        assert np.allclose(odometry.propagate_covariance(cov, theta, inc, alphas), g @ cov @ g.T + v @ m @ v.T)


def test_motion_decomposition_round_trips():
    rng = np.random.default_rng(5)
    for _ in range(200):
        p0 = (rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-3, 3))
        inc = (rng.uniform(-1.5, 1.5), rng.uniform(-1, 1), rng.uniform(-3, 3))
        p1 = odometry.compose(*p0, inc)
        assert np.allclose(odometry.compose(*p0, odometry.decompose_motion(*p0, *p1)), p1, atol=1e-9)
    assert odometry.decompose_motion(0, 0, 0, -0.5, 0, 0) == pytest.approx((0.0, -0.5, 0.0))  # BACK: trans < 0


def test_map_to_boxes_covers_exactly_the_occupied_cells():
    rng = np.random.default_rng(6)
    occ = rng.random((40, 30)) < 0.3
    cover = np.zeros_like(occ, dtype=int)
    for i0, j0, i1, j1 in map_to_boxes(occ):
        cover[i0:i1, j0:j1] += 1
    assert np.array_equal(cover, occ.astype(int))


def test_shipped_arena_matches_its_definition():
    m = arena.load_default_map()
    expected = arena.rasterize_walls(arena.default_arena_walls())
    assert (m.rows, m.cols, m.resolution, m.origin) == (200, 200, 0.05, (0.0, 0.0))
    assert np.array_equal(m.occupied, expected.occupied) and not m.unknown.any()
    assert arena.default_map_path().name == "arena.yaml" and load_map(arena.default_map_path()).source


def test_arena_goal_is_reachable_with_clearance_and_layout_is_asymmetric():
    m = arena.load_default_map()
    x0, x1, y0, y1 = arena.GOAL_REGION
    clearance = ndimage.distance_transform_edt(~m.occupied) * m.resolution
    interior = arena.rasterize_walls(arena.default_arena_walls()[4:]).occupied
    interior_clearance = ndimage.distance_transform_edt(~interior) * m.resolution
    gi, gj = m.world_to_cell(np.array([x0, x1 - 1e-9]), np.array([y0, y1 - 1e-9]))
    goal = (slice(gi[0], gi[1] + 1), slice(gj[0], gj[1] + 1))
    assert m.free[goal].all() and interior_clearance[goal].min() > 1.0  # no interior wall within 1 m
    assert m.is_free(9.5, 9.5) and clearance[m.world_to_cell(9.5, 9.5)] > robot.CIRCUMSCRIBED_RADIUS + 0.05
    # every place the robot fits (clearance > circumscribed radius) is connected to the goal
    fits = clearance > robot.CIRCUMSCRIBED_RADIUS + 0.05
    _, n = ndimage.label(fits)
    assert n == 1
    # the straight diagonal from the lower-left to the goal is blocked
    t = np.linspace(0.05, 0.95, 400)
    assert not m.is_free(0.5 + 9.0 * t, 0.5 + 9.0 * t).all()
    # no rotation or mirror symmetry of the square room survives the interior walls
    occ = m.occupied
    for sym in (
        np.rot90(occ, 1),
        np.rot90(occ, 2),
        np.rot90(occ, 3),
        occ[::-1],
        occ[:, ::-1],
        occ.T,
        np.rot90(occ.T, 2),
    ):
        assert (sym != occ).sum() > 500


def test_odometry_kernel_matches_python_reference():
    rng = np.random.default_rng(7)
    alphas = np.array([0.01, 0.002, 0.003, 0.001])
    odom, cov = np.array([1.0, 2.0, 0.5]), np.diag([0.01, 0.02, 0.003])
    for k in range(300):
        before = np.array([rng.uniform(0, 10), rng.uniform(0, 10), rng.uniform(-3, 3)])
        kind = k % 3  # translation forward/backward with a heading change, pure rotation
        if kind == 2:
            after = before + np.array([0.0, 0.0, rng.uniform(-0.5, 0.5)])
        else:
            d = (0.5 if kind == 0 else -0.5) * rng.uniform(0.1, 1.0)
            after = before + np.array([d * math.cos(before[2]), d * math.sin(before[2]), rng.normal(0, 0.05)])
        after[2] = odometry.wrap_angle(after[2])
        z = rng.standard_normal(3)
        new_odom, new_cov = kernels.odometry_step(before, after, odom, cov, alphas, z)
        motion = odometry.decompose_motion(*before, *after)
        var = odometry.odometry_variances(*motion, alphas)
        inc = tuple(m + math.sqrt(v) * zz for m, v, zz in zip(motion, var, z))
        assert np.allclose(new_odom, odometry.compose(*odom, inc), atol=1e-12)
        assert np.allclose(new_cov, odometry.propagate_covariance(cov, odom[2], inc, alphas), atol=1e-12)
        odom, cov = new_odom, new_cov
    same_odom, same_cov = kernels.odometry_step(before, before, odom, cov, alphas, z)  # no motion: unchanged
    assert np.array_equal(same_odom, odom) and np.array_equal(same_cov, cov)


def test_disc_kernel_matches_reference_and_sweep_stops_the_disc(world):
    rng = np.random.default_rng(4)
    hits = 0
    for _ in range(2000):
        x, y, r = rng.uniform(-0.5, 10.5), rng.uniform(-0.5, 10.5), rng.uniform(0.05, 0.6)
        fast = kernels.disc_hits_boxes(x, y, r, world.boxes)
        assert fast == kernels.disc_hits_boxes_numpy(x, y, r, world.boxes)
        hits += fast
    assert 200 < hits < 1800
    hl, hw, rc = robot.BODY_LENGTH / 2, robot.BODY_WIDTH / 2, robot.CIRCUMSCRIBED_RADIUS
    # the turnable body (circumscribed disc) stops rc from the wall face at x = 0.1, the footprint at hl
    s = kernels.sweep_free_fraction(0.8, 1.5, math.pi, -0.5, 0.0, 0.0, 10, 0.5, 1e-4, hl, hw, world.boxes, rc)
    assert 0.8 - s * 0.5 == pytest.approx(0.1 + rc, abs=2e-4)


def test_jitted_wrap_agrees_with_haql_core_wrap_angle():
    """kernels._wrap is the numba copy of haql_core.robot.wrap_angle: same range, equal up to rounding."""
    from haql_core.robot import wrap_angle

    for a in (math.pi, -math.pi, 0.0):
        assert kernels._wrap(a) == wrap_angle(a)
    a = np.random.default_rng(3).uniform(-20, 20, 5000)
    w = np.array([kernels._wrap(float(v)) for v in a])
    assert np.all(w > -math.pi) and np.all(w <= math.pi)
    np.testing.assert_allclose(w, wrap_angle(a), rtol=0, atol=1e-13)


def test_noise_free_action_codes_agree_with_macro_action(world):
    """The lattice kernel's action codes move as haql_core.robot.MacroAction's translation and rotation say."""
    from haql_core.robot import MacroAction

    hl, hw = robot.BODY_LENGTH / 2, robot.BODY_WIDTH / 2
    cox, coy = world.map.origin
    x0, y0, t0 = 5.0, 5.0, 0.3
    for a in MacroAction:
        x, y, t = kernels.noise_free_action(
            x0,
            y0,
            t0,
            int(a),
            0.5,
            0.35,
            0.05,
            0.1,
            1e-3,
            hl,
            hw,
            False,
            world.clearance,
            cox,
            coy,
            world.map.resolution,
            world.boxes,
        )
        assert (x - x0) * math.cos(t0) + (y - y0) * math.sin(t0) == pytest.approx(0.5 * a.translation)
        assert t - t0 == pytest.approx(0.35 * a.rotation)
