"""Compiled particle-filter kernels (numba) and their plain-numpy reference versions.

Every ``@njit`` kernel here has a ``*_ref`` twin written with numpy (or plain Python where numpy has no
vectorised form) and a test in ``tests/localization/test_kernels.py`` that both give the same result
(STYLE.md, convention 6). Randomness comes in explicitly as a :class:`numpy.random.Generator`; numba draws
from the same bit generator with the same algorithms, so kernel and reference see the identical stream.

Conventions: particles are ``float64 (n, 3)`` rows ``(x, y, theta)`` in the map frame; map arrays are
indexed ``[i, j]`` with row ``i`` along y (``OccupancyMap`` convention); angles in radians.
Sources: Thrun, Burgard & Fox, *Probabilistic Robotics* (2005) — Table 5.6 (sample odometry motion model),
Eq. (6.4)-(6.12) and Table 6.1 (beam model), Table 6.3 (likelihood field), Table 4.4 (low-variance
sampler), Table 8.3 (augmented MCL); Fox (2003), *Adapting the sample size in particle filters through
KLD-sampling*, Eq. (12).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "IMPOSSIBLE_LOG_LIKELIHOOD",
    "angle_wrap_ref",
    "beam_log_likelihoods",
    "beam_log_likelihoods_ref",
    "beam_loglik_table",
    "beam_loglik_table_ref",
    "beam_model_likelihood",
    "beam_normalizers",
    "build_pose_table",
    "build_pose_table_ref",
    "build_range_table",
    "build_range_table_ref",
    "cast_ray",
    "cast_rays_ref",
    "cluster_estimate",
    "cluster_estimate_ref",
    "field_log_likelihoods",
    "field_log_likelihoods_ref",
    "kld_bound",
    "kld_sample_count",
    "kld_sample_count_ref",
    "low_variance_resample",
    "low_variance_resample_ref",
    "pose_beam_log_likelihoods",
    "pose_beam_log_likelihoods_ref",
    "reweight",
    "reweight_ref",
    "sample_motion_odometry",
    "sample_motion_odometry_ref",
]

TWO_PI = 2.0 * math.pi
IMPOSSIBLE_LOG_LIKELIHOOD = -1.0e30
"""Log-likelihood of a particle whose robot centre is outside the map or on a non-free cell."""


def angle_wrap_ref(a):
    """Particle headings wrapped to [-pi, pi) (numpy), as the kernels keep them (the KLD heading bins start at -pi).

    Kept on purpose besides :func:`haql_core.robot.wrap_angle`, the (-pi, pi] convention of every pose outside
    the particle set: the two are equal except at exactly +-pi, where the filter's results stay as they were
    (tests/localization/test_kernels.py checks both and the kernels' loops).
    """
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


# --------------------------------------------------------------------------------------------------------
# Ray casting and the precomputed range table
# --------------------------------------------------------------------------------------------------------
@njit(cache=True)
def cast_ray(occupied, ox, oy, res, x, y, angle, max_range):
    """Distance from ``(x, y)`` along ``angle`` to the first occupied cell (exact grid traversal).

    Amanatides & Woo voxel traversal over the occupancy grid. Returns 0 when the start cell is occupied and
    ``max_range`` when no occupied cell lies within ``max_range`` or the ray leaves the map (no echo). A ray
    through an exact grid corner (e.g. at 45 deg from a cell centre) stops if either side cell is occupied.
    """
    rows, cols = occupied.shape
    gx = (x - ox) / res
    gy = (y - oy) / res
    j = int(math.floor(gx))
    i = int(math.floor(gy))
    if i < 0 or i >= rows or j < 0 or j >= cols:
        return max_range
    if occupied[i, j]:
        return 0.0
    dx = math.cos(angle)
    dy = math.sin(angle)
    max_t = max_range / res
    inf = 1.0e300
    if dx > 1e-15:
        step_j = 1
        t_max_x = (j + 1.0 - gx) / dx
        t_dx = 1.0 / dx
    elif dx < -1e-15:
        step_j = -1
        t_max_x = (j - gx) / dx
        t_dx = -1.0 / dx
    else:
        step_j = 0
        t_max_x = inf
        t_dx = inf
    if dy > 1e-15:
        step_i = 1
        t_max_y = (i + 1.0 - gy) / dy
        t_dy = 1.0 / dy
    elif dy < -1e-15:
        step_i = -1
        t_max_y = (i - gy) / dy
        t_dy = -1.0 / dy
    else:
        step_i = 0
        t_max_y = inf
        t_dy = inf
    while True:
        if t_max_x < t_max_y:
            t = t_max_x
            j += step_j
            t_max_x += t_dx
        elif t_max_y < t_max_x:
            t = t_max_y
            i += step_i
            t_max_y += t_dy
        else:  # exactly through a grid corner: an occupied cell on either side stops the ray
            t = t_max_x
            if t >= max_t:
                return max_range
            ii = i + step_i
            jj = j + step_j
            if 0 <= ii < rows and occupied[ii, j]:
                return t * res
            if 0 <= jj < cols and occupied[i, jj]:
                return t * res
            i = ii
            j = jj
            t_max_x += t_dx
            t_max_y += t_dy
        if t >= max_t:
            return max_range
        if i < 0 or i >= rows or j < 0 or j >= cols:
            return max_range
        if occupied[i, j]:
            return t * res


def cast_rays_ref(occupied, ox, oy, res, x, y, angle, max_range, step_fraction=0.01):
    """Reference for :func:`cast_ray`: dense sampling along each ray (vectorised over rays).

    Accurate to ``step_fraction * res``; used only to check the exact traversal.
    """
    x, y, angle = (np.atleast_1d(np.asarray(v, dtype=np.float64)) for v in (x, y, angle))
    rows, cols = occupied.shape
    step = step_fraction * res
    t = np.arange(0.0, max_range + step, step)
    px = x[:, None] + t[None, :] * np.cos(angle)[:, None]
    py = y[:, None] + t[None, :] * np.sin(angle)[:, None]
    j = np.floor((px - ox) / res).astype(np.int64)
    i = np.floor((py - oy) / res).astype(np.int64)
    inside = (i >= 0) & (i < rows) & (j >= 0) & (j < cols)
    hit = np.zeros_like(inside)
    hit[inside] = occupied[i[inside], j[inside]]
    # once the ray has left the map it never echoes
    left = np.cumsum(~inside, axis=1) > 0
    hit &= ~left
    first = np.where(hit.any(axis=1), hit.argmax(axis=1), -1)
    out = np.where(first >= 0, t[np.maximum(first, 0)], max_range)
    return np.minimum(out, max_range)


@njit(cache=True)
def build_range_table(occupied, ox, oy, res, n_headings, cone_offsets, max_range, quantum):
    """Expected sonar range for every map cell x heading, quantized to ``uint16`` multiples of ``quantum``.

    For cell centre ``c`` and heading bin ``h`` (angle ``2 pi h / n_headings``) the entry is the minimum over
    the cone rays at angles ``2 pi h / n_headings + cone_offsets`` of the exact ray-cast distance (a sonar
    echoes from the nearest surface inside its cone, as the simulator measures it). Occupied cells get 0.
    """
    rows, cols = occupied.shape
    n_off = cone_offsets.shape[0]
    step = TWO_PI / n_headings
    # cone rays at a whole number of heading bins reuse the axis ray of that bin (cast once per cell)
    shift = np.zeros(n_off, dtype=np.int64)
    shared = np.zeros(n_off, dtype=np.bool_)
    for k in range(n_off):
        q = cone_offsets[k] / step
        if abs(q - math.floor(q + 0.5)) < 1e-9:
            shared[k] = True
            shift[k] = int(math.floor(q + 0.5))
    table = np.zeros((rows, cols, n_headings), dtype=np.uint16)
    axis = np.empty(n_headings)
    for i in range(rows):
        y = oy + (i + 0.5) * res
        for j in range(cols):
            if occupied[i, j]:
                continue
            x = ox + (j + 0.5) * res
            for h in range(n_headings):
                axis[h] = cast_ray(occupied, ox, oy, res, x, y, h * step, max_range)
            for h in range(n_headings):
                m = max_range
                for k in range(n_off):
                    if shared[k]:
                        r = axis[(h + shift[k]) % n_headings]
                    else:
                        r = cast_ray(occupied, ox, oy, res, x, y, h * step + cone_offsets[k], m)
                    m = min(m, r)
                table[i, j, h] = int(math.floor(m / quantum + 0.5))
    return table


def build_range_table_ref(occupied, ox, oy, res, n_headings, cone_offsets, max_range, quantum):
    """Reference for :func:`build_range_table` (numpy over all rays of a cell, using :func:`cast_rays_ref`)."""
    rows, cols = occupied.shape
    offs = np.asarray(cone_offsets, dtype=np.float64)
    angles = (np.arange(n_headings)[:, None] * (2 * np.pi / n_headings) + offs[None, :]).ravel()
    table = np.zeros((rows, cols, n_headings), dtype=np.uint16)
    for i in range(rows):
        for j in range(cols):
            if occupied[i, j]:
                continue
            x, y = ox + (j + 0.5) * res, oy + (i + 0.5) * res
            r = cast_rays_ref(
                occupied, ox, oy, res, np.full(angles.size, x), np.full(angles.size, y), angles, max_range
            )
            table[i, j] = np.floor(r.reshape(n_headings, offs.size).min(axis=1) / quantum + 0.5).astype(np.uint16)
    return table


@njit(cache=True)
def build_pose_table(occupied, sensor_table, ox, oy, res, mounts, no_echo):
    """Expected range of every beam for the robot centred on each cell, at each heading bin.

    ``out[i, j, h, k]`` is the :func:`build_range_table` entry of sonar ``k`` when the robot centre is at the
    centre of cell ``(i, j)`` with heading ``2 pi h / n_headings``: the sensor's cell and the heading bin
    nearest to ``heading + beam angle``; a sensor outside the map reads ``no_echo``. One lookup of 8
    contiguous entries per particle makes the sensor update about 4x faster than per-beam geometry.
    """
    rows, cols, nh = sensor_table.shape
    nb = mounts.shape[0]
    step = TWO_PI / nh
    # per heading and beam: sensor offset from the cell centre (in cells) and the beam's heading bin
    dx = np.empty((nh, nb))
    dy = np.empty((nh, nb))
    hb = np.empty((nh, nb), dtype=np.int64)
    for h in range(nh):
        th = h * step
        c = math.cos(th)
        s = math.sin(th)
        for k in range(nb):
            dx[h, k] = (c * mounts[k, 0] - s * mounts[k, 1]) / res
            dy[h, k] = (s * mounts[k, 0] + c * mounts[k, 1]) / res
            hb[h, k] = int(math.floor((th + mounts[k, 2]) / step + 0.5)) % nh
    out = np.zeros((rows, cols, nh, nb), dtype=np.uint16)
    for i in range(rows):
        gy = ((oy + (i + 0.5) * res) - oy) / res
        for j in range(cols):
            if occupied[i, j]:
                continue
            gx = ((ox + (j + 0.5) * res) - ox) / res
            for h in range(nh):
                for k in range(nb):
                    sj = int(math.floor(gx + dx[h, k]))
                    si = int(math.floor(gy + dy[h, k]))
                    if si < 0 or si >= rows or sj < 0 or sj >= cols:
                        out[i, j, h, k] = no_echo
                    else:
                        out[i, j, h, k] = sensor_table[si, sj, hb[h, k]]
    return out


def build_pose_table_ref(occupied, sensor_table, ox, oy, res, mounts, no_echo):
    """Reference for :func:`build_pose_table` (numpy, vectorised over cells, headings and beams)."""
    rows, cols, nh = sensor_table.shape
    step = 2 * np.pi / nh
    ii, jj, hh = np.meshgrid(np.arange(rows), np.arange(cols), np.arange(nh), indexing="ij")
    th = (hh * step)[..., None]
    gx, gy = (((ox + (jj + 0.5) * res) - ox) / res)[..., None], (((oy + (ii + 0.5) * res) - oy) / res)[..., None]
    sj = np.floor(gx + (np.cos(th) * mounts[:, 0] - np.sin(th) * mounts[:, 1]) / res).astype(np.int64)
    si = np.floor(gy + (np.sin(th) * mounts[:, 0] + np.cos(th) * mounts[:, 1]) / res).astype(np.int64)
    inside = (si >= 0) & (si < rows) & (sj >= 0) & (sj < cols)
    hb = np.floor((th + mounts[:, 2]) / step + 0.5).astype(np.int64) % nh
    out = np.full(si.shape, no_echo, dtype=np.uint16)
    out[inside] = sensor_table[si[inside], sj[inside], hb[inside]]
    out[occupied] = 0
    return out


# --------------------------------------------------------------------------------------------------------
# Motion model
# --------------------------------------------------------------------------------------------------------
@njit(cache=True)
def _cos_sin_small(e):
    """cos(e), sin(e): Taylor series for |e| < 0.5 (error < 1e-13), math.cos/sin otherwise."""
    if -0.5 < e < 0.5:
        e2 = e * e
        c = 1.0 - e2 / 2.0 * (
            1.0 - e2 / 12.0 * (1.0 - e2 / 30.0 * (1.0 - e2 / 56.0 * (1.0 - e2 / 90.0 * (1.0 - e2 / 132.0))))
        )
        s = e * (
            1.0
            - e2
            / 6.0
            * (1.0 - e2 / 20.0 * (1.0 - e2 / 42.0 * (1.0 - e2 / 72.0 * (1.0 - e2 / 110.0 * (1.0 - e2 / 156.0)))))
        )
        return c, s
    return math.cos(e), math.sin(e)


@njit(cache=True)
def sample_motion_odometry(
    particles, n, rot1, trans, rot2, rot1_noise, rot2_noise, a1, a2, a3, a4, rng, cos_th, sin_th
):
    """Sample odometry motion model, in place (Probabilistic Robotics, Table 5.6; nav2_amcl DifferentialMotionModel).

    Standard deviations: ``rot1``: sqrt(a1 rot1^2 + a2 trans^2), ``trans``: sqrt(a3 trans^2 + a4 (rot1^2 +
    rot2^2)), ``rot2``: sqrt(a1 rot2^2 + a2 trans^2), where the rotation terms use ``rot1_noise`` /
    ``rot2_noise`` (the rotation folded to [0, pi/2] so that driving backwards is not a half turn). Three
    standard normals are drawn per particle in the order rot1, trans, rot2.

    ``cos_th``/``sin_th`` hold cos/sin of each particle's heading and are kept up to date: the new values come
    from angle-addition formulas (the noise angles are small), which saves four transcendental calls per
    particle here and in the sensor kernels.
    """
    s_r1 = math.sqrt(a1 * rot1_noise * rot1_noise + a2 * trans * trans)
    s_t = math.sqrt(a3 * trans * trans + a4 * (rot1_noise * rot1_noise + rot2_noise * rot2_noise))
    s_r2 = math.sqrt(a1 * rot2_noise * rot2_noise + a2 * trans * trans)
    cr1 = math.cos(rot1)
    sr1 = math.sin(rot1)
    cr2 = math.cos(rot2)
    sr2 = math.sin(rot2)
    for p in range(n):
        e1 = s_r1 * rng.standard_normal()
        t = trans - s_t * rng.standard_normal()
        e2 = s_r2 * rng.standard_normal()
        c0 = cos_th[p]
        s0 = sin_th[p]
        # heading after the first rotation: theta + rot1 - e1
        ca = c0 * cr1 - s0 * sr1
        sa = s0 * cr1 + c0 * sr1
        ce, se = _cos_sin_small(e1)
        c1 = ca * ce + sa * se
        s1 = sa * ce - ca * se
        particles[p, 0] += t * c1
        particles[p, 1] += t * s1
        # final heading: + rot2 - e2
        cb = c1 * cr2 - s1 * sr2
        sb = s1 * cr2 + c1 * sr2
        ce, se = _cos_sin_small(e2)
        cos_th[p] = cb * ce + sb * se
        sin_th[p] = sb * ce - cb * se
        th = particles[p, 2] + (rot1 - e1) + (rot2 - e2)
        while th >= math.pi:  # [-pi, pi), as angle_wrap_ref
            th -= TWO_PI
        while th < -math.pi:
            th += TWO_PI
        particles[p, 2] = th


def sample_motion_odometry_ref(particles, n, rot1, trans, rot2, rot1_noise, rot2_noise, a1, a2, a3, a4, rng):
    """Reference for :func:`sample_motion_odometry` (numpy, same draws; returns the new cos/sin of the headings)."""
    s_r1 = np.sqrt(a1 * rot1_noise**2 + a2 * trans**2)
    s_t = np.sqrt(a3 * trans**2 + a4 * (rot1_noise**2 + rot2_noise**2))
    s_r2 = np.sqrt(a1 * rot2_noise**2 + a2 * trans**2)
    e = rng.standard_normal((n, 3))
    r1 = rot1 - s_r1 * e[:, 0]
    t = trans - s_t * e[:, 1]
    r2 = rot2 - s_r2 * e[:, 2]
    p = particles[:n]
    th = p[:, 2] + r1
    p[:, 0] += t * np.cos(th)
    p[:, 1] += t * np.sin(th)
    p[:, 2] = angle_wrap_ref(th + r2)
    return np.cos(th + r2), np.sin(th + r2)


# --------------------------------------------------------------------------------------------------------
# Beam sensor model
# --------------------------------------------------------------------------------------------------------
@njit(cache=True)
def beam_normalizers(z_star, min_range, max_range, sigma_hit, lambda_short):
    """Normalizers eta of p_hit and p_short for each expected range (Probabilistic Robotics, Eq. 6.5 and 6.8).

    p_hit is a Gaussian truncated to [min_range, max_range]; p_short an exponential truncated to [0, z*].
    """
    n = z_star.shape[0]
    eta_hit = np.empty(n)
    eta_short = np.empty(n)
    s = sigma_hit * math.sqrt(2.0)
    for b in range(n):
        zs = z_star[b]
        mass = 0.5 * (math.erf((max_range - zs) / s) - math.erf((min_range - zs) / s))
        eta_hit[b] = 1.0 / mass if mass > 1e-12 else 0.0
        tail = 1.0 - math.exp(-lambda_short * zs)
        eta_short[b] = 1.0 / tail if tail > 1e-12 else 0.0
    return eta_hit, eta_short


@njit(cache=True)
def beam_model_likelihood(
    z, z_star, eta_hit, eta_short, min_range, max_range, z_hit, z_short, z_max, z_rand, sigma_hit, lambda_short
):
    """p(z | z*) of the beam model: hit/short/max/rand mixture (Probabilistic Robotics, Eq. 6.12, Table 6.1).

    ``z`` is a measured range already clipped to [min_range, max_range]; a reading at ``max_range`` ("no echo")
    carries the point mass of p_max.
    """
    p = 0.0
    d = (z - z_star) / sigma_hit
    p += z_hit * eta_hit * math.exp(-0.5 * d * d) / (sigma_hit * math.sqrt(2.0 * math.pi))
    if z <= z_star:
        p += z_short * eta_short * lambda_short * math.exp(-lambda_short * z)
    if z >= max_range - 1e-3:
        p += z_max
    p += z_rand / (max_range - min_range)
    return p


@njit(cache=True)
def beam_loglik_table(
    ranges, z_star, eta_hit, eta_short, min_range, max_range, z_hit, z_short, z_max, z_rand, sigma_hit, lambda_short
):
    """Log-likelihood log p(z_k | z*_b) for every beam k and every quantized expected range b (one row per beam).

    Same values as :func:`beam_model_likelihood` per entry, with the per-reading terms hoisted out of the loop
    and the Gaussian skipped beyond 10 sigma (where it is below 2e-22 of its peak).
    """
    nb = ranges.shape[0]
    nz = z_star.shape[0]
    out = np.empty((nb, nz))
    g = z_hit / (sigma_hit * math.sqrt(2.0 * math.pi))
    inv_s = 1.0 / sigma_hit
    p_rand = z_rand / (max_range - min_range)
    for k in range(nb):
        z = min(max(ranges[k], min_range), max_range)
        short = z_short * lambda_short * math.exp(-lambda_short * z)
        base = p_rand + (z_max if z >= max_range - 1e-3 else 0.0)
        for b in range(nz):
            zs = z_star[b]
            p = base
            d = (z - zs) * inv_s
            if -10.0 < d < 10.0:
                p += g * eta_hit[b] * math.exp(-0.5 * d * d)
            if z <= zs:
                p += eta_short[b] * short
            out[k, b] = math.log(p)
    return out


def beam_loglik_table_ref(ranges, z_star, min_range, max_range, z_hit, z_short, z_max, z_rand, sigma_hit, lambda_short):
    """Reference for :func:`beam_normalizers` + :func:`beam_loglik_table` (numpy/scipy, vectorised)."""
    from scipy.stats import expon, norm

    z = np.clip(np.asarray(ranges, dtype=np.float64), min_range, max_range)[:, None]
    zs = np.asarray(z_star, dtype=np.float64)[None, :]
    mass = norm.cdf(max_range, zs, sigma_hit) - norm.cdf(min_range, zs, sigma_hit)
    eta_hit = np.where(mass > 1e-12, 1.0 / np.maximum(mass, 1e-300), 0.0)
    tail = expon.cdf(zs, scale=1.0 / lambda_short)
    eta_short = np.where(tail > 1e-12, 1.0 / np.maximum(tail, 1e-300), 0.0)
    p = z_hit * eta_hit * norm.pdf(z, zs, sigma_hit)
    p = p + np.where(z <= zs, z_short * eta_short * expon.pdf(z, scale=1.0 / lambda_short), 0.0)
    p = p + np.where(z >= max_range - 1e-3, z_max, 0.0)
    p = p + z_rand / (max_range - min_range)
    return np.log(p)


@njit(cache=True)
def beam_log_likelihoods(particles, n, robot_free, table, ox, oy, res, mounts, loglik, out, cos_th, sin_th):
    """Sum over beams of log p(z_k | x) for each particle, by lookup in the range table.

    The sensor sits at the mount offset rotated by the particle heading; its expected range is the table
    entry at the sensor's cell and the nearest heading bin of ``theta + beam angle``. A sensor outside the
    map sees "no echo" (the last, max-range bin). Particles whose centre is not on a free cell get
    :data:`IMPOSSIBLE_LOG_LIKELIHOOD`. ``loglik[k, b]`` is :func:`beam_loglik_table`; ``cos_th``/``sin_th``
    hold cos/sin of each particle heading (kept by :func:`sample_motion_odometry`).
    """
    rows, cols, nh = table.shape
    inv_dh = nh / TWO_PI
    inv_res = 1.0 / res
    nbeams = mounts.shape[0]
    last = loglik.shape[1] - 1
    hoff = np.empty(nbeams)
    for k in range(nbeams):  # + 2 nh keeps the bin index positive so that int() is floor()
        hoff[k] = mounts[k, 2] * inv_dh + 0.5 + 2.0 * nh
    for p in range(n):
        th = particles[p, 2]
        c0 = cos_th[p]
        s0 = sin_th[p]
        fx = (particles[p, 0] - ox) * inv_res
        fy = (particles[p, 1] - oy) * inv_res
        if fx < 0.0 or fy < 0.0 or fx >= cols or fy >= rows or not robot_free[int(fy), int(fx)]:
            out[p] = IMPOSSIBLE_LOG_LIKELIHOOD
            continue
        c = c0 * inv_res
        s = s0 * inv_res
        hth = th * inv_dh
        ll = 0.0
        for k in range(nbeams):
            mx = mounts[k, 0]
            my = mounts[k, 1]
            sx = fx + c * mx - s * my
            sy = fy + s * mx + c * my
            if sx < 0.0 or sy < 0.0 or sx >= cols or sy >= rows:
                b = last
            else:
                h = int(hth + hoff[k])
                while h >= nh:
                    h -= nh
                b = table[int(sy), int(sx), h]
                b = min(b, last)
            ll += loglik[k, b]
        out[p] = ll
    return out


@njit(cache=True)
def pose_beam_log_likelihoods(particles, n, robot_free, pose_table, ox, oy, res, loglik, out, cos_th, sin_th):
    """Same as :func:`beam_log_likelihoods` with the per-pose table of :func:`build_pose_table`.

    The particle's cell and nearest heading bin select one row of expected ranges (one per beam); the
    log-likelihood is the sum of ``loglik[k, row[k]]``.
    """
    rows, cols, nh, nb = pose_table.shape
    inv_dh = nh / TWO_PI
    inv_res = 1.0 / res
    last = loglik.shape[1] - 1
    for p in range(n):
        th = particles[p, 2]
        fx = (particles[p, 0] - ox) * inv_res
        fy = (particles[p, 1] - oy) * inv_res
        if fx < 0.0 or fy < 0.0 or fx >= cols or fy >= rows or not robot_free[int(fy), int(fx)]:
            out[p] = IMPOSSIBLE_LOG_LIKELIHOOD
            continue
        h = int(th * inv_dh + 0.5 + nh)  # th >= -pi, so the argument is positive and int() is floor()
        while h >= nh:
            h -= nh
        row = pose_table[int(fy), int(fx), h]
        ll = 0.0
        for k in range(nb):
            b = row[k]
            b = min(b, last)
            ll += loglik[k, b]
        out[p] = ll
    return out


def pose_beam_log_likelihoods_ref(particles, n, robot_free, pose_table, ox, oy, res, loglik):
    """Reference for :func:`pose_beam_log_likelihoods` (numpy)."""
    rows, cols, nh, nb = pose_table.shape
    p = particles[:n]
    ci, cj = np.floor((p[:, 1] - oy) / res).astype(np.int64), np.floor((p[:, 0] - ox) / res).astype(np.int64)
    ok = (ci >= 0) & (ci < rows) & (cj >= 0) & (cj < cols)
    ok[ok] = robot_free[ci[ok], cj[ok]]
    h = np.floor(p[:, 2] * nh / (2 * np.pi) + 0.5).astype(np.int64) % nh
    b = np.zeros((n, nb), dtype=np.int64)
    b[ok] = pose_table[ci[ok], cj[ok], h[ok]]
    b = np.minimum(b, loglik.shape[1] - 1)
    ll = loglik[np.arange(nb)[None, :], b].sum(axis=1)
    return np.where(ok, ll, IMPOSSIBLE_LOG_LIKELIHOOD)


def beam_log_likelihoods_ref(particles, n, robot_free, table, ox, oy, res, mounts, loglik):
    """Reference for :func:`beam_log_likelihoods` (numpy, vectorised over particles and beams)."""
    rows, cols, nh = table.shape
    p = particles[:n]
    x, y, th = p[:, 0:1], p[:, 1:2], p[:, 2:3]
    ci, cj = np.floor((p[:, 1] - oy) / res).astype(np.int64), np.floor((p[:, 0] - ox) / res).astype(np.int64)
    ok = (ci >= 0) & (ci < rows) & (cj >= 0) & (cj < cols)
    ok[ok] = robot_free[ci[ok], cj[ok]]
    mx, my, ma = mounts[:, 0], mounts[:, 1], mounts[:, 2]
    sx = x + np.cos(th) * mx - np.sin(th) * my
    sy = y + np.sin(th) * mx + np.cos(th) * my
    sj, si = np.floor((sx - ox) / res).astype(np.int64), np.floor((sy - oy) / res).astype(np.int64)
    inside = (si >= 0) & (si < rows) & (sj >= 0) & (sj < cols)
    h = np.floor((th + ma) * nh / (2 * np.pi) + 0.5).astype(np.int64) % nh
    last = loglik.shape[1] - 1
    b = np.full(sx.shape, last, dtype=np.int64)
    b[inside] = np.minimum(table[si[inside], sj[inside], h[inside]], last)
    ll = loglik[np.arange(mounts.shape[0])[None, :], b].sum(axis=1)
    return np.where(ok, ll, IMPOSSIBLE_LOG_LIKELIHOOD)


# --------------------------------------------------------------------------------------------------------
# Likelihood-field sensor model
# --------------------------------------------------------------------------------------------------------
@njit(cache=True)
def field_log_likelihoods(
    particles, n, robot_free, field_loglik, ox, oy, res, mounts, ranges, max_range, outside_loglik, out, cos_th, sin_th
):
    """Likelihood-field model along each beam axis (Probabilistic Robotics, Table 6.3; nav2 likelihood_field).

    ``field_loglik[i, j]`` = log(z_hit exp(-d^2 / 2 sigma^2) + z_rand / z_max) with ``d`` the distance from the
    cell to the nearest obstacle. The end point of beam ``k`` is ``ranges[k]`` along its axis; max-range
    readings are skipped (as in nav2), end points outside the map score ``outside_loglik``.
    ``cos_th``/``sin_th`` hold cos/sin of each particle heading.
    """
    rows, cols = field_loglik.shape
    nbeams = mounts.shape[0]
    for p in range(n):
        x = particles[p, 0]
        y = particles[p, 1]
        th = particles[p, 2]
        c = cos_th[p]
        s = sin_th[p]
        j = int(math.floor((x - ox) / res))
        i = int(math.floor((y - oy) / res))
        if i < 0 or i >= rows or j < 0 or j >= cols or not robot_free[i, j]:
            out[p] = IMPOSSIBLE_LOG_LIKELIHOOD
            continue
        ll = 0.0
        for k in range(nbeams):
            z = ranges[k]
            if z >= max_range - 1e-3:
                continue
            mx = mounts[k, 0]
            my = mounts[k, 1]
            a = th + mounts[k, 2]
            ex = x + c * mx - s * my + z * math.cos(a)
            ey = y + s * mx + c * my + z * math.sin(a)
            ej = int(math.floor((ex - ox) / res))
            ei = int(math.floor((ey - oy) / res))
            if ei < 0 or ei >= rows or ej < 0 or ej >= cols:
                ll += outside_loglik
            else:
                ll += field_loglik[ei, ej]
        out[p] = ll
    return out


def field_log_likelihoods_ref(
    particles, n, robot_free, field_loglik, ox, oy, res, mounts, ranges, max_range, outside_loglik
):
    """Reference for :func:`field_log_likelihoods` (numpy, vectorised)."""
    rows, cols = field_loglik.shape
    p = particles[:n]
    x, y, th = p[:, 0:1], p[:, 1:2], p[:, 2:3]
    ci, cj = np.floor((p[:, 1] - oy) / res).astype(np.int64), np.floor((p[:, 0] - ox) / res).astype(np.int64)
    ok = (ci >= 0) & (ci < rows) & (cj >= 0) & (cj < cols)
    ok[ok] = robot_free[ci[ok], cj[ok]]
    mx, my, ma = mounts[:, 0], mounts[:, 1], mounts[:, 2]
    z = np.asarray(ranges, dtype=np.float64)[None, :]
    ex = x + np.cos(th) * mx - np.sin(th) * my + z * np.cos(th + ma)
    ey = y + np.sin(th) * mx + np.cos(th) * my + z * np.sin(th + ma)
    ej, ei = np.floor((ex - ox) / res).astype(np.int64), np.floor((ey - oy) / res).astype(np.int64)
    inside = (ei >= 0) & (ei < rows) & (ej >= 0) & (ej < cols)
    val = np.full(ex.shape, outside_loglik)
    val[inside] = field_loglik[ei[inside], ej[inside]]
    val = np.where(z >= max_range - 1e-3, 0.0, val)
    return np.where(ok, val.sum(axis=1), IMPOSSIBLE_LOG_LIKELIHOOD)


# --------------------------------------------------------------------------------------------------------
# Weights and resampling
# --------------------------------------------------------------------------------------------------------
@njit(cache=True)
def reweight(weights, loglik, n):
    """Multiply normalized weights by the likelihoods, in place, and renormalize.

    Returns ``(ess, mean_likelihood)`` where ``ess = 1 / sum w^2`` (effective sample size of the new weights)
    and ``mean_likelihood = sum_i w_old_i p_i`` (the w_avg of augmented MCL, Probabilistic Robotics Table 8.3).
    If every particle is impossible the weights become uniform and the mean likelihood is 0.
    """
    m = -math.inf
    for p in range(n):
        m = max(m, loglik[p])
    total = 0.0
    for p in range(n):
        weights[p] *= math.exp(loglik[p] - m)
        total += weights[p]
    if m <= IMPOSSIBLE_LOG_LIKELIHOOD * 0.5 or total <= 0.0:
        for p in range(n):
            weights[p] = 1.0 / n
        return float(n), 0.0
    sq = 0.0
    for p in range(n):
        weights[p] /= total
        sq += weights[p] * weights[p]
    return 1.0 / sq, total * math.exp(m)


def reweight_ref(weights, loglik, n):
    """Reference for :func:`reweight` (numpy)."""
    ll = loglik[:n]
    m = ll.max()
    w = weights[:n] * np.exp(ll - m)
    total = w.sum()
    if m <= IMPOSSIBLE_LOG_LIKELIHOOD * 0.5 or total <= 0.0:
        weights[:n] = 1.0 / n
        return float(n), 0.0
    weights[:n] = w / total
    return 1.0 / np.sum(weights[:n] ** 2), total * np.exp(m)


@njit(cache=True)
def low_variance_resample(weights, n_in, n_out, u0, out_idx):
    """Low-variance (systematic) sampler: ``n_out`` indices from normalized weights (Probabilistic Robotics, Table 4.4).

    ``u0`` in [0, 1) is the single random offset; pointers are ``(u0 + m) / n_out``.
    """
    c = weights[0]
    i = 0
    for m in range(n_out):
        u = (u0 + m) / n_out
        while u > c and i < n_in - 1:
            i += 1
            c += weights[i]
        out_idx[m] = i
    return out_idx


def low_variance_resample_ref(weights, n_in, n_out, u0):
    """Reference for :func:`low_variance_resample` (numpy searchsorted on the cumulative weights)."""
    cum = np.cumsum(weights[:n_in])
    u = (u0 + np.arange(n_out)) / n_out
    return np.minimum(np.searchsorted(cum, u, side="left"), n_in - 1)


# --------------------------------------------------------------------------------------------------------
# KLD-sampling
# --------------------------------------------------------------------------------------------------------
@njit(cache=True)
def kld_bound(k, pf_err, pf_z):
    """Fox (2003), Eq. (12): samples needed so the KL error stays below ``pf_err`` with quantile ``pf_z``, k bins.

    Wilson-Hilferty approximation of the chi-square quantile; ``pf_z`` is used as the standard normal quantile
    exactly as nav2_amcl's ``pf_z`` is.
    """
    if k <= 1.0:
        return 0.0
    a = 2.0 / (9.0 * (k - 1.0))
    x = 1.0 - a + math.sqrt(a) * pf_z
    return (k - 1.0) / (2.0 * pf_err) * x * x * x


@njit(cache=True)
def _expected_bins(bin_w, k, n, w_random, n_random_bins):
    keep = 1.0 - w_random
    e = 0.0
    for b in range(k):
        w = keep * bin_w[b]
        if w >= 1.0:
            e += 1.0
        elif w > 0.0:
            e += 1.0 - math.exp(n * math.log1p(-w))
    if w_random > 0.0 and n_random_bins > 0:
        q = w_random / n_random_bins
        e += n_random_bins * (1.0 - math.exp(n * math.log1p(-q))) if q < 1.0 else n_random_bins
    return e


@njit(cache=True)
def kld_sample_count(bin_w, k, pf_err, pf_z, min_particles, max_particles, w_random=0.0, n_random_bins=0):
    """Particle count of KLD-sampling (Fox 2003, Table 1) for the weighted set with bin masses ``bin_w[:k]``.

    Fox's sampler draws until ``n >= kld_bound(k(n))``, ``k(n)`` the bins hit so far. We use the expected
    number of hit bins after ``n`` draws, ``E[k(n)] = sum_b 1 - (1 - p_b)^n``, and return the smallest ``n`` in
    ``[min_particles, max_particles]`` with ``n >= kld_bound(E[k(n)])`` (bisection; both sides grow with n).
    The draws come from the mixture ``p_b = (1 - w_random) bin_w[b]`` plus ``w_random`` spread uniformly over
    ``n_random_bins`` bins (random-particle injection; the occupied bins are counted among them only once
    approximately, which slightly overestimates ``E[k]``).
    """
    lo = min_particles
    hi = max_particles
    if hi <= lo:
        return hi
    if hi < kld_bound(_expected_bins(bin_w, k, float(hi), w_random, n_random_bins), pf_err, pf_z):
        return hi
    if lo >= kld_bound(_expected_bins(bin_w, k, float(lo), w_random, n_random_bins), pf_err, pf_z):
        return lo
    while hi - lo > 1:  # invariant: lo fails, hi satisfies
        mid = (lo + hi) // 2
        if mid >= kld_bound(_expected_bins(bin_w, k, float(mid), w_random, n_random_bins), pf_err, pf_z):
            hi = mid
        else:
            lo = mid
    return hi


def kld_sample_count_ref(bin_w, pf_err, pf_z, min_particles, max_particles, w_random=0.0, n_random_bins=0):
    """Reference for :func:`kld_sample_count`: scan every n in [min, max] (numpy)."""
    w = (1.0 - w_random) * np.asarray(bin_w, dtype=np.float64)
    for n in range(min_particles, max_particles + 1):
        ek = np.sum(1.0 - (1.0 - w) ** n)
        if w_random > 0 and n_random_bins > 0:
            ek += n_random_bins * (1.0 - (1.0 - w_random / n_random_bins) ** n)
        if ek <= 1.0:
            bound = 0.0
        else:
            a = 2.0 / (9.0 * (ek - 1.0))
            bound = (ek - 1.0) / (2.0 * pf_err) * (1.0 - a + np.sqrt(a) * pf_z) ** 3
        if n >= bound:
            return n
    return max_particles


# --------------------------------------------------------------------------------------------------------
# Binning, main cluster and pose estimate
# --------------------------------------------------------------------------------------------------------
@njit(cache=True)
def cluster_estimate(
    particles,
    weights,
    cos_th,
    sin_th,
    n,
    ox,
    oy,
    bin_xy,
    bin_th,
    nbx,
    nby,
    nbt,
    labels,
    bin_w_dense,
    particle_bin,
    touched,
    comp_w,
    stack,
    est,
    cov,
):
    """Bin the weighted particles, find the heaviest connected cluster, and its weighted mean and covariance.

    Bins are ``bin_xy`` x ``bin_xy`` x ``bin_th`` (nav2_amcl's kd-tree uses 0.5 m, 0.5 m, 10 deg); clusters are
    26-connected groups of occupied bins with the heading wrapping around. Writes ``est = (x, y, theta)``
    (circular mean for theta, from ``cos_th``/``sin_th`` = cos/sin of the headings) and the 3x3 ``cov`` of the
    main cluster; the scratch arrays ``labels`` (-1 filled) and ``bin_w_dense`` (0 filled) are restored.

    Returns:
        ``(k, cluster_weight)``; ``comp_w[:k]`` then holds the mass of each occupied bin (input of
        :func:`kld_sample_count`).
    """
    k = 0
    inv_xy = 1.0 / bin_xy
    inv_th = 1.0 / bin_th
    for p in range(n):
        fx = (particles[p, 0] - ox) * inv_xy
        fy = (particles[p, 1] - oy) * inv_xy
        bx = int(fx) if fx > 0.0 else 0
        by = int(fy) if fy > 0.0 else 0
        ft = (particles[p, 2] + math.pi) * inv_th
        bt = int(ft) if ft > 0.0 else 0
        bx = min(max(bx, 0), nbx - 1)
        by = min(max(by, 0), nby - 1)
        bt = min(max(bt, 0), nbt - 1)
        b = (bx * nby + by) * nbt + bt
        particle_bin[p] = b
        if labels[b] == -1:
            labels[b] = -2
            touched[k] = b
            k += 1
        bin_w_dense[b] += weights[p]
    # connected components (labels >= 0), component weights in comp_w
    n_comp = 0
    for t in range(k):
        b0 = touched[t]
        if labels[b0] != -2:
            continue
        c = n_comp
        n_comp += 1
        labels[b0] = c
        wsum = 0.0
        top = 0
        stack[top] = b0
        top += 1
        while top > 0:
            top -= 1
            b = stack[top]
            wsum += bin_w_dense[b]
            bt = b % nbt
            by = (b // nbt) % nby
            bx = b // (nbt * nby)
            for ddx in range(-1, 2):
                xx = bx + ddx
                if xx < 0 or xx >= nbx:
                    continue
                for ddy in range(-1, 2):
                    yy = by + ddy
                    if yy < 0 or yy >= nby:
                        continue
                    for ddt in range(-1, 2):
                        tt = (bt + ddt) % nbt
                        nb = (xx * nby + yy) * nbt + tt
                        if labels[nb] == -2:
                            labels[nb] = c
                            stack[top] = nb
                            top += 1
        comp_w[c] = wsum
    best = 0
    for c in range(n_comp):
        if comp_w[c] > comp_w[best]:
            best = c
    cluster_weight = comp_w[best]
    # weighted mean and covariance of the best cluster
    sw = 0.0
    sx = 0.0
    sy = 0.0
    sc = 0.0
    ss = 0.0
    for p in range(n):
        if labels[particle_bin[p]] == best:
            w = weights[p]
            sw += w
            sx += w * particles[p, 0]
            sy += w * particles[p, 1]
            sc += w * cos_th[p]
            ss += w * sin_th[p]
    if sw <= 0.0:  # all-zero weights in the cluster: fall back to equal weights
        sw = 0.0
        for p in range(n):
            if labels[particle_bin[p]] == best:
                sw += 1.0
                sx += particles[p, 0]
                sy += particles[p, 1]
                sc += cos_th[p]
                ss += sin_th[p]
        uniform = True
    else:
        uniform = False
    mx = sx / sw
    my = sy / sw
    mt = math.atan2(ss, sc)
    for a in range(3):
        for b in range(3):
            cov[a, b] = 0.0
    for p in range(n):
        if labels[particle_bin[p]] == best:
            w = 1.0 if uniform else weights[p]
            d0 = particles[p, 0] - mx
            d1 = particles[p, 1] - my
            d2 = particles[p, 2] - mt
            if d2 >= math.pi:  # [-pi, pi), as angle_wrap_ref
                d2 -= TWO_PI
            elif d2 < -math.pi:
                d2 += TWO_PI
            cov[0, 0] += w * d0 * d0
            cov[0, 1] += w * d0 * d1
            cov[0, 2] += w * d0 * d2
            cov[1, 1] += w * d1 * d1
            cov[1, 2] += w * d1 * d2
            cov[2, 2] += w * d2 * d2
    for a in range(3):
        for b in range(a, 3):
            cov[a, b] /= sw
            cov[b, a] = cov[a, b]
    est[0] = mx
    est[1] = my
    est[2] = mt
    # bin masses for KLD, then restore the scratch arrays
    for t in range(k):
        b = touched[t]
        comp_w[t] = bin_w_dense[b]
        bin_w_dense[b] = 0.0
        labels[b] = -1
    return k, cluster_weight


def cluster_estimate_ref(particles, weights, n, ox, oy, bin_xy, bin_th, nbx, nby, nbt):
    """Reference for :func:`cluster_estimate` (plain Python sets/dicts + numpy).

    Returns ``(est, cov, bin_masses, cluster_weight)``; ``bin_masses`` is sorted (its order is not defined).
    """
    p = particles[:n]
    w = weights[:n]
    bx = np.clip(np.floor((p[:, 0] - ox) / bin_xy).astype(int), 0, nbx - 1)
    by = np.clip(np.floor((p[:, 1] - oy) / bin_xy).astype(int), 0, nby - 1)
    bt = np.clip(np.floor((p[:, 2] + np.pi) / bin_th).astype(int), 0, nbt - 1)
    keys = list(zip(bx.tolist(), by.tolist(), bt.tolist()))
    mass: dict = {}
    for key, wi in zip(keys, w):
        mass[key] = mass.get(key, 0.0) + wi
    label: dict = {}
    comps = []
    for key in mass:
        if key in label:
            continue
        c = len(comps)
        label[key] = c
        todo, total = [key], 0.0
        while todo:
            cur = todo.pop()
            total += mass[cur]
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    for dt in (-1, 0, 1):
                        nb = (cur[0] + dx, cur[1] + dy, (cur[2] + dt) % nbt)
                        if nb in mass and nb not in label:
                            label[nb] = c
                            todo.append(nb)
        comps.append(total)
    best = int(np.argmax(comps))
    sel = np.array([label[key] == best for key in keys])
    ws = w[sel] if w[sel].sum() > 0 else np.ones(sel.sum())
    q = p[sel]
    mx, my = np.average(q[:, 0], weights=ws), np.average(q[:, 1], weights=ws)
    mt = np.arctan2(np.sum(ws * np.sin(q[:, 2])), np.sum(ws * np.cos(q[:, 2])))
    d = np.stack([q[:, 0] - mx, q[:, 1] - my, angle_wrap_ref(q[:, 2] - mt)], axis=1)
    cov = (d * ws[:, None]).T @ d / ws.sum()
    return np.array([mx, my, mt]), cov, np.sort(np.array(list(mass.values()))), comps[best]
