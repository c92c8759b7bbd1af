"""Behaviour of the MCL core on small synthetic maps with an independent ray-marching sonar (no haql_sim)."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest
from haql_core.occupancy_map import OccupancyMap
from haql_localization.core import (
    LocalizationError,
    MclConfig,
    MonteCarloLocalization,
    SonarGeometry,
    odometry_delta,
)
from mcl_testing import SONAR, asymmetric_map, move, rect_map, sonar_ranges, wrap

from haql_localization import kernels as K

MAP = asymmetric_map()
# The synthetic sonar of mcl_testing has the filter's own cone model (no model error), so these mechanics tests
# use a sharp sigma_hit; the default (0.4) is tuned against the simulator (haql-mcl-bench --starts).
BASE = MclConfig(max_particles=4000, min_particles=200, seed=3, sigma_hit=0.15)


def _err(est, true):
    return math.hypot(est.x - true[0], est.y - true[1]), abs(wrap(est.theta - true[2]))


def _clear(occ_map, pose, radius=0.35):
    a = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    xs = np.concatenate([[pose[0]], pose[0] + radius * np.cos(a)])
    ys = np.concatenate([[pose[1]], pose[1] + radius * np.sin(a)])
    return bool(occ_map.is_free(xs, ys).all())


def _walk(mcl, occ_map, start, actions, rng, odom_noise=0.0, sonar_noise=0.02):
    """Drive the true robot through ``actions`` (trans, rot); feed noisy odometry and sonar; return errors."""
    true, odom = start, (0.0, 0.0, 0.0)
    errs = []
    est = mcl.update(odom, sonar_ranges(occ_map, true, noise=sonar_noise, rng=rng))
    errs.append(_err(est, true))
    for trans, rot in actions:
        nxt = move(true, trans, rot)
        if not _clear(occ_map, nxt):
            trans, nxt = 0.0, move(true, 0.0, rot)  # blocked: turn in place
        true = nxt
        odom = move(odom, trans * (1 + odom_noise * rng.standard_normal()), rot + odom_noise * rng.standard_normal())
        est = mcl.update(odom, sonar_ranges(occ_map, true, noise=sonar_noise, rng=rng))
        errs.append(_err(est, true))
    return np.array(errs), est, true


def _random_actions(rng, n):
    choices = [(0.3, 0.0), (0.0, 0.35), (0.0, -0.35), (0.3, 0.0)]
    return [choices[i] for i in rng.integers(0, 4, n)]


def test_stationary_robot_concentrates_at_true_pose():
    mcl = MonteCarloLocalization(MAP, SONAR, BASE)
    true = (2.2, 0.7, 2.0)
    mcl.set_initial_pose(2.0, 0.9, 1.8, np.diag([0.09, 0.09, 0.1]))
    spread0 = np.std(mcl.particles[:, :2], axis=0).sum()
    rng = np.random.default_rng(0)
    for _ in range(15):
        est = mcl.update((0.0, 0.0, 0.0), sonar_ranges(MAP, true, noise=0.02, rng=rng))
    pos, ang = _err(est, true)
    assert pos < 0.06 and ang < 0.05
    assert est.converged and est.cluster_weight > 0.95
    assert np.std(mcl.particles[:, :2], axis=0).sum() < 0.2 * spread0
    assert np.sqrt(est.covariance[0, 0] + est.covariance[1, 1]) < 0.1


@pytest.mark.parametrize("case", ["translation", "rotation", "arc"])
def test_motion_model_mean_and_variance_match_alphas(case):
    n = 200_000
    a1, a2, a3, a4 = 0.04, 0.02, 0.03, 0.01
    p = np.zeros((n, 3))
    if case == "translation":  # rot1 = rot2 = 0: x ~ N(1, a3), y ~ 0, theta ~ N(0, 2 a2)
        old, new = (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)
    elif case == "rotation":  # trans = 0: theta ~ N(0.8, a1 0.8^2); no translation noise except a4 terms
        old, new = (0.0, 0.0, 0.0), (0.0, 0.0, 0.8)
    else:
        old, new = (1.0, 2.0, 0.3), (1.5, 2.4, 1.2)
    rot1, trans, rot2, rn1, rn2 = odometry_delta(old, new)
    p[:] = old
    K.sample_motion_odometry(
        p, n, rot1, trans, rot2, rn1, rn2, a1, a2, a3, a4, np.random.default_rng(1), np.cos(p[:, 2]), np.sin(p[:, 2])
    )
    # the same decomposition applied by hand, with the textbook variances (Probabilistic Robotics, Table 5.6)
    var_r1 = a1 * rn1**2 + a2 * trans**2
    var_t = a3 * trans**2 + a4 * (rn1**2 + rn2**2)
    var_r2 = a1 * rn2**2 + a2 * trans**2
    mean_th = wrap(new[2])
    dth = np.remainder(p[:, 2] - mean_th + np.pi, 2 * np.pi) - np.pi
    assert abs(dth.mean()) < 0.005
    assert abs(dth.var() - (var_r1 + var_r2)) < 0.03 * (var_r1 + var_r2) + 1e-9
    if case == "translation":
        # x = t cos(r1), y = t sin(r1) with t ~ N(1, var_t), r1 ~ N(0, var_r1) independent
        e_cos, e_cos2 = math.exp(-var_r1 / 2), (1 + math.exp(-2 * var_r1)) / 2
        assert abs(p[:, 0].mean() - e_cos) < 0.002 and abs(p[:, 1].mean()) < 0.002
        assert abs(p[:, 0].var() - ((1 + var_t) * e_cos2 - e_cos**2)) < 0.03 * var_t
        assert abs(p[:, 1].var() - (1 + var_t) * (1 - e_cos2)) < 0.03 * var_r1
    if case == "rotation":
        assert var_t == 0 or np.abs(p[:, :2]).max() < 10 * math.sqrt(var_t) + 1e-12
        assert abs(dth.var() - a1 * 0.8**2) < 0.03 * a1 * 0.8**2
    if case == "arc":
        assert abs(p[:, 0].mean() - 1.5) < 0.01 and abs(p[:, 1].mean() - 2.4) < 0.01


def test_motion_model_without_noise_is_exact():
    cfg = dataclasses.replace(
        BASE,
        alpha1=0.0,
        alpha2=0.0,
        alpha3=0.0,
        alpha4=0.0,
        resample_ess_ratio=0.0,
        recovery_alpha_slow=0.0,
        recovery_alpha_fast=0.0,
    )  # no resampling: particles stay
    mcl = MonteCarloLocalization(MAP, SONAR, cfg)
    odom0, odom1 = (5.0, -1.0, 0.5), (5.0 + 0.3 * math.cos(0.5), -1.0 + 0.3 * math.sin(0.5), 0.9)
    mcl.update(odom0, np.full(8, 3.0))  # first call: no motion
    before = mcl.particles.copy()
    mcl.update(odom1, np.full(8, 3.0))  # 0.3 m straight ahead, then a 0.4 rad turn, in every particle's frame
    moved = before.copy()
    moved[:, 0] += 0.3 * np.cos(before[:, 2])
    moved[:, 1] += 0.3 * np.sin(before[:, 2])
    moved[:, 2] = K.angle_wrap_ref(before[:, 2] + 0.4)
    np.testing.assert_allclose(mcl.particles, moved, atol=1e-9)


def test_backward_motion_is_not_a_half_turn():
    rot1, trans, rot2, rn1, rn2 = odometry_delta((0.0, 0.0, 0.0), (-0.5, 0.0, 0.0))
    assert abs(abs(rot1) - math.pi) < 1e-12 and rn1 < 1e-12 and rn2 < 1e-12 and abs(trans - 0.5) < 1e-12
    p = np.zeros((50_000, 3))
    K.sample_motion_odometry(
        p,
        50_000,
        rot1,
        trans,
        rot2,
        rn1,
        rn2,
        0.05,
        0.0,
        0.0,
        0.0,
        np.random.default_rng(0),
        np.ones(50_000),
        np.zeros(50_000),
    )
    assert abs(p[:, 0].mean() + 0.5) < 1e-9 and np.abs(K.angle_wrap_ref(p[:, 2])).max() < 1e-9


def test_kld_reduces_the_particle_count_after_convergence():
    mcl = MonteCarloLocalization(MAP, SONAR, BASE)
    assert mcl.n_particles == BASE.max_particles
    rng = np.random.default_rng(1)
    errs, est, _ = _walk(mcl, MAP, (0.5, 2.0, 0.0), _random_actions(rng, 25), rng)
    assert errs[-1][0] < 0.15
    assert est.n_particles <= BASE.max_particles // 5
    assert est.n_particles >= BASE.min_particles
    fixed = MonteCarloLocalization(MAP, SONAR, dataclasses.replace(BASE, min_particles=BASE.max_particles))
    _walk(fixed, MAP, (0.5, 2.0, 0.0), _random_actions(np.random.default_rng(1), 5), np.random.default_rng(1))
    assert fixed.n_particles == BASE.max_particles


@pytest.mark.parametrize("start", [(0.5, 2.4, -0.5), (3.5, 0.6, 2.5), (2.0, 2.5, 3.0)])
def test_global_localization_converges(start):
    mcl = MonteCarloLocalization(MAP, SONAR, BASE)
    rng = np.random.default_rng(int(start[0] * 10))
    errs, est, _ = _walk(mcl, MAP, start, _random_actions(rng, 40), rng, odom_noise=0.02)
    assert np.median(errs[-15:, 0]) < 0.1 and np.median(errs[-15:, 1]) < 0.1
    assert est.converged


@pytest.mark.parametrize("model", ["beam", "likelihood_field"])
def test_sensor_models_localize_from_a_rough_initial_pose(model):
    cfg = dataclasses.replace(BASE, sensor_model=model, sigma_hit=0.1)
    mcl = MonteCarloLocalization(MAP, SONAR, cfg)
    true = (3.2, 1.2, 0.3)
    mcl.set_initial_pose(3.0, 1.4, 0.5, np.diag([0.05, 0.05, 0.05]))
    rng = np.random.default_rng(4)
    errs, _, _ = _walk(mcl, MAP, true, _random_actions(rng, 20), rng)
    assert np.median(errs[-8:, 0]) < 0.12 and np.median(errs[-8:, 1]) < 0.12


def test_kidnapped_robot_recovers():
    cfg = dataclasses.replace(BASE, seed=5)
    mcl = MonteCarloLocalization(MAP, SONAR, cfg)
    rng = np.random.default_rng(5)
    true = (0.5, 2.4, -0.3)
    mcl.set_initial_pose(*true, np.diag([0.01, 0.01, 0.01]))
    errs, _, _ = _walk(mcl, MAP, true, _random_actions(rng, 10), rng)
    assert errs[-1][0] < 0.1
    # kidnap: the robot is carried to the other side of the room, odometry does not notice
    errs, est, true = _walk(mcl, MAP, (3.4, 0.5, 2.0), _random_actions(rng, 80), rng)
    assert errs[0][0] > 1.0
    assert np.median(errs[-10:, 0]) < 0.12 and np.median(errs[-10:, 1]) < 0.12


def test_no_recovery_without_random_particles():
    """Control for the kidnapping test: with recovery disabled the filter stays lost."""
    cfg = dataclasses.replace(BASE, seed=5, recovery_alpha_slow=0.0, recovery_alpha_fast=0.0)
    mcl = MonteCarloLocalization(MAP, SONAR, cfg)
    rng = np.random.default_rng(5)
    true = (0.5, 2.4, -0.3)
    mcl.set_initial_pose(*true, np.diag([0.01, 0.01, 0.01]))
    _walk(mcl, MAP, true, _random_actions(rng, 10), rng)
    errs, _, _ = _walk(mcl, MAP, (3.4, 0.5, 2.0), _random_actions(rng, 40), rng)
    assert np.median(errs[-10:, 0]) > 0.5


def test_same_seed_same_numbers_different_seed_different():
    def run(seed):
        mcl = MonteCarloLocalization(MAP, SONAR, dataclasses.replace(BASE, seed=seed))
        rng = np.random.default_rng(0)
        errs, est, _ = _walk(mcl, MAP, (0.5, 2.0, 0.0), _random_actions(rng, 6), rng)
        return np.array([est.x, est.y, est.theta, est.n_particles]), mcl.particles.copy()

    a, pa = run(11)
    b, pb = run(11)
    c, _ = run(12)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(pa, pb)
    assert not np.array_equal(a, c)


def test_keyed_updates_depend_only_on_seed_and_data_since_global_localization():
    """With sensor stamps, what happened before a global localization (other updates, other draws) is forgotten."""
    rng = np.random.default_rng(3)
    poses = [(0.5 + 0.2 * k, 2.0, 0.1 * k) for k in range(5)]
    seq = [
        ((0.2 * k, 0.0, 0.1 * k), sonar_ranges(MAP, p, noise=0.02, rng=rng), 1000 + 7 * k) for k, p in enumerate(poses)
    ]

    def run(prefix_updates, extra_draws):
        mcl = MonteCarloLocalization(MAP, SONAR, dataclasses.replace(BASE, seed=5))
        for k in range(prefix_updates):  # history to erase; the last odometry too (else a motion is applied)
            mcl.update((9.0 + k, -3.0, 1.0), sonar_ranges(MAP, (3.0, 0.5, 1.0)), stamp_ns=10 + k)
        mcl.rng.random(extra_draws)
        mcl.global_localization()
        out = [mcl.update(odom, r, stamp_ns=t) for odom, r, t in seq]
        return np.array([[e.x, e.y, e.theta, e.n_particles] for e in out]), mcl.particles.copy()

    a, pa = run(0, 0)
    b, pb = run(3, 17)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(pa, pb)
    mcl = MonteCarloLocalization(MAP, SONAR, dataclasses.replace(BASE, seed=6))  # another seed, other numbers
    c = np.array([[e.x, e.y, e.theta, e.n_particles] for e in (mcl.update(odom, r, stamp_ns=t) for odom, r, t in seq)])
    assert not np.array_equal(a, c)
    with pytest.raises(LocalizationError, match="stamp_ns"):
        mcl.update(seq[0][0], seq[0][1], stamp_ns=-1)


def test_bad_inputs_are_rejected_and_leave_the_state_intact():
    mcl = MonteCarloLocalization(MAP, SONAR, BASE)
    mcl.update((0.0, 0.0, 0.0), sonar_ranges(MAP, (1.5, 2.0, 0.0)))
    before = (mcl.particles.copy(), mcl.weights.copy(), mcl.estimate)
    bad = [
        lambda: mcl.update((0.0, 0.0, 0.0), np.ones(7)),
        lambda: mcl.update((0.0, 0.0, 0.0), np.array([1, 2, np.nan, 1, 1, 1, 1, 1.0])),
        lambda: mcl.update((0.0, 0.0, 0.0), np.array([1, 2, np.inf, 1, 1, 1, 1, 1.0])),
        lambda: mcl.update((0.0, np.nan, 0.0), np.ones(8)),
        lambda: mcl.update((0.0, 0.0), np.ones(8)),
        lambda: mcl.update((0.0, 0.0, 0.0), np.ones((2, 4))),
        lambda: mcl.set_initial_pose(10.0, 1.0, 0.0),
        lambda: mcl.set_initial_pose(1.0, -0.5, 0.0),
        lambda: mcl.set_initial_pose(1.0, 1.0, float("nan")),
        lambda: mcl.set_initial_pose(1.0, 1.0, 0.0, np.eye(2)),
        lambda: mcl.set_initial_pose(1.0, 1.0, 0.0, -np.eye(3)),
    ]
    for call in bad:
        with pytest.raises(LocalizationError) as exc:
            call()
        assert "\n" not in str(exc.value) and len(str(exc.value)) > 10
    np.testing.assert_array_equal(mcl.particles, before[0])
    np.testing.assert_array_equal(mcl.weights, before[1])
    assert mcl.estimate is before[2]


def test_bad_maps_and_configs_are_rejected():
    empty = OccupancyMap(occupied=np.zeros((0, 0), dtype=bool), unknown=np.zeros((0, 0), dtype=bool), resolution=0.05)
    with pytest.raises(LocalizationError, match="empty"):
        MonteCarloLocalization(empty, SONAR, BASE)
    full = rect_map(1.0, 1.0, [(0.0, 0.0, 1.0, 1.0)])
    with pytest.raises(LocalizationError, match="no free cell"):
        MonteCarloLocalization(full, SONAR, BASE)
    for kwargs in (
        {"min_particles": 10, "max_particles": 5},
        {"sensor_model": "laser"},
        {"sigma_hit": 0.0},
        {"alpha1": -1.0},
        {"resample_ess_ratio": 1.5},
        {"max_particles": 0},
        {"pf_err": float("nan")},
    ):
        with pytest.raises(LocalizationError, match=next(iter(kwargs))):
            MclConfig(**kwargs)
    with pytest.raises(LocalizationError, match="mounts"):
        SonarGeometry(np.zeros((8, 2)), 0.2, 0.1, 3.0)
    with pytest.raises(LocalizationError, match="min_range"):
        SonarGeometry(np.zeros((8, 3)), 0.2, 3.0, 1.0)


def test_per_beam_lookup_agrees_with_pose_table():
    """Maps too large for the per-pose table fall back to per-beam lookups: same filter behaviour."""
    rng = np.random.default_rng(2)
    big = MonteCarloLocalization(MAP, SONAR, BASE)
    small = MonteCarloLocalization(MAP, SONAR, dataclasses.replace(BASE, pose_table_max_mb=1e-3))
    assert big._pose_table is not None and small._pose_table is None
    e1, _, _ = _walk(big, MAP, (0.5, 2.0, 0.0), _random_actions(rng, 20), rng)
    rng = np.random.default_rng(2)
    e2, _, _ = _walk(small, MAP, (0.5, 2.0, 0.0), _random_actions(rng, 20), rng)
    assert np.median(e1[-5:, 0]) < 0.1 and np.median(e2[-5:, 0]) < 0.1


def test_core_imports_without_rclpy():
    code = (
        "import sys; sys.modules['rclpy'] = None\n"
        "import haql_localization.core, haql_localization.kernels, haql_localization.bench\n"
        "assert 'rclpy' not in [m for m in sys.modules if sys.modules[m] is not None]\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr


def test_bench_global_starts_reports_settling_and_rejects_unknown_fields(capsys, tmp_path):
    from haql_localization.bench import main

    assert (
        main(
            [
                "--skip-speed",
                "--skip-accuracy",
                "--starts",
                "2",
                "--start-actions",
                "25",
                "--no-progress",
                "--set",
                "sigma_hit=0.3",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "global starts (2 x 25 actions, sigma_hit 0.3)" in out
    import json

    g = json.loads((tmp_path / "config.json").read_text())["global_starts"]
    assert len(g["settled_step"]) == 2 and all(0 <= s <= 25 for s in g["settled_step"])
    assert 0.0 <= g["wrong_steps"] <= 1.0
    assert main(["--skip-speed", "--skip-accuracy", "--set", "sigma_hitt=0.3", "--out", str(tmp_path)]) == 2
    assert "sigma_hitt" in capsys.readouterr().err
