"""Every numba kernel of haql_localization.kernels agrees with its plain-numpy reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
from mcl_testing import MOUNTS, asymmetric_map

from haql_localization import kernels as K

MAP = asymmetric_map()
OCC = np.ascontiguousarray(MAP.occupied)
RES = MAP.resolution


def _particles(rng, n, occ_map=MAP):
    p = np.empty((n, 3))
    p[:, 0] = rng.uniform(-0.2, occ_map.width + 0.2, n)
    p[:, 1] = rng.uniform(-0.2, occ_map.height + 0.2, n)
    p[:, 2] = rng.uniform(-math.pi, math.pi, n)
    return p


def test_cast_ray_matches_dense_marching():
    rng = np.random.default_rng(1)
    xs, ys = rng.uniform(0.05, 3.95, 300), rng.uniform(0.05, 2.95, 300)
    angs = rng.uniform(-math.pi, math.pi, 300)
    angs[:8] = [0.0, math.pi / 2, math.pi, -math.pi / 2, 0.0, math.pi / 2, math.pi, -math.pi / 2]  # axis-aligned
    fast = np.array([K.cast_ray(OCC, 0.0, 0.0, RES, x, y, a, 3.0) for x, y, a in zip(xs, ys, angs)])
    ref = K.cast_rays_ref(OCC, 0.0, 0.0, RES, xs, ys, angs, 3.0)
    assert np.max(np.abs(fast - ref)) <= 0.011 * RES
    assert (fast < 3.0).sum() > 200  # most rays hit something in a 4 m x 3 m room
    # start in an occupied cell: 0; ray leaving an open map: max range
    assert K.cast_ray(OCC, 0.0, 0.0, RES, 0.01, 0.01, 0.3, 3.0) == 0.0
    diag = np.zeros((4, 4), dtype=bool)
    diag[1, 2] = diag[2, 1] = True  # two cells touching at a corner: a 45 deg ray through it stops there
    assert abs(K.cast_ray(diag, 0.0, 0.0, 1.0, 0.5, 0.5, math.pi / 4, 9.0) - 1.5 * math.sqrt(2)) < 1e-9
    open_map = np.zeros((10, 10), dtype=bool)
    assert K.cast_ray(open_map, 0.0, 0.0, RES, 0.25, 0.25, 0.7, 3.0) == 3.0


@pytest.mark.parametrize("offsets_deg", [[0.0], [-7.5, 0.0, 7.5], [-5.0, 1.0, 5.0]])
def test_range_table_matches_reference(offsets_deg):
    occ = OCC[20:40, 10:40].copy()  # 1.0 m x 1.5 m corner with walls around
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    offs = np.radians(offsets_deg)
    fast = K.build_range_table(occ, 1.0, 2.0, RES, 24, offs, 2.0, 0.01)
    ref = K.build_range_table_ref(occ, 1.0, 2.0, RES, 24, offs, 2.0, 0.01)
    # the reference marches in 0.01-cell steps: it can miss a ray clipping a wall corner, or leak through the
    # corner point between two diagonal wall cells (rays at exactly 45 deg from cell centres); the exact traversal
    # stops there, so where they differ by more than one quantum the table must be the shorter one
    d = fast.astype(int) - ref.astype(int)
    assert (np.abs(d) <= 1).mean() > 0.995 and (d == 0).mean() > 0.85
    assert np.all(d[np.abs(d) > 1] < 0)
    assert (fast[occ] == 0).all() and fast[~occ].min() > 0


def test_pose_table_matches_reference():
    occ = OCC[:30, :40].copy()
    sensor = K.build_range_table(occ, 0.0, 0.0, RES, 36, np.radians([-7.5, 0.0, 7.5]), 3.0, 0.01)
    fast = K.build_pose_table(occ, sensor, 0.0, 0.0, RES, MOUNTS, 300)
    ref = K.build_pose_table_ref(occ, sensor, 0.0, 0.0, RES, MOUNTS, 300)
    np.testing.assert_array_equal(fast, ref)
    assert (fast == 300).any()  # sensors outside the map read no echo


def test_motion_kernel_matches_reference():
    p0 = _particles(np.random.default_rng(2), 500)
    args = (0.2, 0.5, -0.1, 0.2, 0.1, 0.05, 0.02, 0.04, 0.01)
    a, b = p0.copy(), p0.copy()
    c, s = np.cos(p0[:, 2]), np.sin(p0[:, 2])
    for _ in range(50):  # cos/sin are carried by angle addition: check they do not drift
        K.sample_motion_odometry(a, 500, *args, rng_a := np.random.default_rng(7), c, s)
        rc, rs = K.sample_motion_odometry_ref(b, 500, *args, rng_b := np.random.default_rng(7))
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
        np.testing.assert_allclose(c, rc, rtol=0, atol=1e-12)
        np.testing.assert_allclose(s, rs, rtol=0, atol=1e-12)
    assert rng_a.random() == rng_b.random()  # same number of draws
    assert np.all(a[:, 2] >= -math.pi) and np.all(a[:, 2] < math.pi)
    # large noise angles take the exact cos/sin branch
    big = (0.2, 0.5, -0.1, 0.2, 0.1, 50.0, 5.0, 0.04, 0.01)
    a, b = p0.copy(), p0.copy()
    c, s = np.cos(p0[:, 2]), np.sin(p0[:, 2])
    K.sample_motion_odometry(a, 500, *big, np.random.default_rng(3), c, s)
    rc, _ = K.sample_motion_odometry_ref(b, 500, *big, np.random.default_rng(3))
    np.testing.assert_allclose(a, b, atol=1e-9)
    np.testing.assert_allclose(c, rc, atol=1e-12)


def test_beam_loglik_table_matches_reference():
    ranges = np.array([0.05, 0.4, 1.0, 2.99, 3.0, 3.5, 1.7, 0.1])
    zs = np.clip(np.arange(301) * 0.01, 0.1, 3.0)
    params = (0.1, 3.0, 0.6, 0.1, 0.05, 0.25, 0.12, 0.2)
    eh, es = K.beam_normalizers(zs, 0.1, 3.0, 0.12, 0.2)
    fast = K.beam_loglik_table(ranges, zs, eh, es, *params)
    ref = K.beam_loglik_table_ref(ranges, zs, *params)
    np.testing.assert_allclose(fast, ref, rtol=1e-10, atol=1e-12)
    # the likelihood peaks where the expected range equals the reading
    assert abs(zs[np.argmax(fast[2])] - 1.0) < 0.015


def _loglik_inputs(rng):
    sensor = K.build_range_table(OCC, 0.0, 0.0, RES, 48, np.radians([-7.5, 0.0, 7.5]), 3.0, 0.01)
    zs = np.clip(np.arange(301) * 0.01, 0.1, 3.0)
    eh, es = K.beam_normalizers(zs, 0.1, 3.0, 0.15, 0.1)
    ll = K.beam_loglik_table(rng.uniform(0.1, 3.0, 8), zs, eh, es, 0.1, 3.0, 0.7, 0.05, 0.05, 0.2, 0.15, 0.1)
    return sensor, ll


def test_beam_log_likelihoods_match_reference():
    rng = np.random.default_rng(3)
    sensor, ll = _loglik_inputs(rng)
    p = _particles(rng, 2000)
    out, c, s = np.empty(2000), np.cos(p[:, 2]), np.sin(p[:, 2])
    K.beam_log_likelihoods(p, 2000, ~OCC, sensor, 0.0, 0.0, RES, MOUNTS, ll, out, c, s)
    ref = K.beam_log_likelihoods_ref(p, 2000, ~OCC, sensor, 0.0, 0.0, RES, MOUNTS, ll)
    np.testing.assert_allclose(out, ref, rtol=1e-12)
    assert (out == K.IMPOSSIBLE_LOG_LIKELIHOOD).sum() > 50  # outside the map / in walls


def test_pose_beam_log_likelihoods_match_reference():
    rng = np.random.default_rng(4)
    sensor, ll = _loglik_inputs(rng)
    pose = K.build_pose_table(OCC, sensor, 0.0, 0.0, RES, MOUNTS, 300)
    p = _particles(rng, 2000)
    out, c, s = np.empty(2000), np.cos(p[:, 2]), np.sin(p[:, 2])
    K.pose_beam_log_likelihoods(p, 2000, ~OCC, pose, 0.0, 0.0, RES, ll, out, c, s)
    ref = K.pose_beam_log_likelihoods_ref(p, 2000, ~OCC, pose, 0.0, 0.0, RES, ll)
    np.testing.assert_allclose(out, ref, rtol=1e-12)
    # at cell centres and bin headings the pose table equals the per-beam geometry
    i, j = np.nonzero(~OCC)
    pick = rng.choice(i.size, 300, replace=False)
    q = np.stack([(j[pick] + 0.5) * RES, (i[pick] + 0.5) * RES, rng.integers(-24, 24, 300) * (2 * np.pi / 48)], 1)
    a, b = np.empty(300), np.empty(300)
    c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
    K.pose_beam_log_likelihoods(q, 300, ~OCC, pose, 0.0, 0.0, RES, ll, a, c, s)
    K.beam_log_likelihoods(q, 300, ~OCC, sensor, 0.0, 0.0, RES, MOUNTS, ll, b, c, s)
    assert np.mean(np.isclose(a, b)) > 0.97  # rare differences: sensor exactly on a cell edge


def test_field_log_likelihoods_match_reference():
    rng = np.random.default_rng(5)
    field = np.log(0.7 * np.exp(-rng.uniform(0, 4, OCC.shape)) + 0.05)
    p = _particles(rng, 1500)
    ranges = np.array([0.5, 3.0, 1.2, 0.8, 2.0, 3.0, 0.3, 1.1])
    out, c, s = np.empty(1500), np.cos(p[:, 2]), np.sin(p[:, 2])
    K.field_log_likelihoods(p, 1500, ~OCC, field, 0.0, 0.0, RES, MOUNTS, ranges, 3.0, math.log(0.05), out, c, s)
    ref = K.field_log_likelihoods_ref(p, 1500, ~OCC, field, 0.0, 0.0, RES, MOUNTS, ranges, 3.0, math.log(0.05))
    np.testing.assert_allclose(out, ref, rtol=1e-12)


def test_reweight_matches_reference():
    rng = np.random.default_rng(6)
    ll = rng.normal(-10, 3, 1000)
    ll[:10] = K.IMPOSSIBLE_LOG_LIKELIHOOD
    w0 = rng.random(1000)
    w0 /= w0.sum()
    a, b = w0.copy(), w0.copy()
    ra, rb = K.reweight(a, ll, 1000), K.reweight_ref(b, ll, 1000)
    np.testing.assert_allclose(a, b, rtol=1e-12)
    np.testing.assert_allclose(ra, rb, rtol=1e-10)
    np.testing.assert_allclose(ra[1], np.sum(w0 * np.exp(ll)), rtol=1e-10)  # w_avg of augmented MCL
    assert a[:10].max() == 0.0 and abs(a.sum() - 1) < 1e-12
    # all impossible: uniform weights, zero average likelihood
    c = w0.copy()
    assert K.reweight(c, np.full(1000, K.IMPOSSIBLE_LOG_LIKELIHOOD), 1000) == (1000.0, 0.0)
    assert np.allclose(c, 1e-3)


def test_low_variance_resample_matches_reference():
    rng = np.random.default_rng(8)
    for n_in, n_out in ((100, 100), (1000, 37), (5, 1000)):
        w = rng.random(n_in) ** 4
        w /= w.sum()
        u0 = rng.random()
        out = np.empty(n_out, dtype=np.int64)
        K.low_variance_resample(w, n_in, n_out, u0, out)
        np.testing.assert_array_equal(out, K.low_variance_resample_ref(w, n_in, n_out, u0))
        counts = np.bincount(out, minlength=n_in)
        assert np.all(np.abs(counts - w * n_out) < 1.0 + 1e-9)  # low variance: within one copy of n_out * w


@pytest.mark.parametrize("k_bins", [1, 2, 5, 40, 400])
def test_kld_sample_count_matches_reference(k_bins):
    rng = np.random.default_rng(k_bins)
    w = rng.random(k_bins) ** 2
    w /= w.sum()
    fast = K.kld_sample_count(w, k_bins, 0.05, 0.99, 50, 5000)
    ref = K.kld_sample_count_ref(w, 0.05, 0.99, 50, 5000)
    assert fast == ref
    if k_bins == 1:
        assert fast == 50


def test_kld_count_grows_with_spread():
    counts = [K.kld_sample_count(np.full(k, 1.0 / k), k, 0.05, 0.99, 10, 100000) for k in (2, 10, 100, 1000)]
    assert counts == sorted(counts) and counts[-1] > 10 * counts[0]
    # Fox (2003) Eq. (12) with k = 100 equally likely bins: about 1,200 samples for eps = 0.05, z = 0.99
    assert abs(K.kld_bound(100, 0.05, 0.99) - 1.2e3) < 100


def test_cluster_estimate_matches_reference():
    rng = np.random.default_rng(9)
    a = rng.normal([1.0, 1.0, 3.1], [0.1, 0.1, 0.05], (600, 3))  # around the heading wrap
    b = rng.normal([3.0, 2.0, -1.0], [0.1, 0.1, 0.1], (400, 3))
    p = np.concatenate([a, b])
    p[:, 2] = (p[:, 2] + np.pi) % (2 * np.pi) - np.pi
    w = np.where(np.arange(1000) < 600, 2.0, 1.0)
    w /= w.sum()
    nbx, nby, nbt = 9, 7, 36
    labels, bw = np.full(nbx * nby * nbt, -1, dtype=np.int64), np.zeros(nbx * nby * nbt)
    scratch = [
        np.zeros(1000, dtype=np.int64),
        np.zeros(1000, dtype=np.int64),
        np.zeros(1000),
        np.zeros(1000, dtype=np.int64),
    ]
    est, cov = np.zeros(3), np.zeros((3, 3))
    k, cw = K.cluster_estimate(
        p,
        w,
        np.cos(p[:, 2]),
        np.sin(p[:, 2]),
        1000,
        0.0,
        0.0,
        0.5,
        math.radians(10),
        nbx,
        nby,
        nbt,
        labels,
        bw,
        scratch[0],
        scratch[1],
        scratch[2],
        scratch[3],
        est,
        cov,
    )
    r_est, r_cov, r_mass, r_cw = K.cluster_estimate_ref(p, w, 1000, 0.0, 0.0, 0.5, math.radians(10), nbx, nby, nbt)
    np.testing.assert_allclose(est, r_est, atol=1e-12)
    np.testing.assert_allclose(cov, r_cov, atol=1e-12)
    np.testing.assert_allclose(np.sort(scratch[2][:k]), r_mass, atol=1e-15)
    assert abs(cw - r_cw) < 1e-12 and abs(cw - 0.75) < 1e-9  # the heavier cluster holds 1200/1600
    assert abs(est[0] - 1.0) < 0.02 and abs(abs(est[2]) - 3.1) < 0.02
    assert (labels == -1).all() and (bw == 0).all()  # scratch restored


def test_particle_heading_convention_is_kept_at_the_boundary():
    """Particle headings stay in [-pi, pi) (angle_wrap_ref and the kernel loop), haql_core.robot.wrap_angle's
    (-pi, pi] elsewhere: equal except at exactly +-pi."""
    from haql_core.robot import wrap_angle

    a = np.concatenate([np.random.default_rng(4).uniform(-10, 10, 5000), [math.pi, -math.pi]])
    ref, one = K.angle_wrap_ref(a), wrap_angle(a)
    edge = np.abs(one) == math.pi
    assert np.array_equal(ref[~edge], one[~edge]) and np.all(ref[edge] == -math.pi)
    p = np.zeros((1, 3))
    p[0, 2] = math.pi - 0.5
    assert p[0, 2] + 0.5 == math.pi  # the noise-free motion below ends exactly at pi
    c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
    K.sample_motion_odometry(p, 1, 0.5, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, np.random.default_rng(0), c, s)
    assert p[0, 2] == -math.pi
