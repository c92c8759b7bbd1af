"""numba kernels of the simulator, each with a plain-numpy reference (tests check that both agree).

The walls are the axis-aligned boxes the pybullet world is built from (``World.boxes``), so casting the
sonar rays against them in 2-D gives the same ranges as ``pybullet.rayTestBatch``, and a separating-axis
test of the robot's rectangular footprint gives the same contacts as ``pybullet.getClosestPoints`` on the
URDF (both tested), at a fraction of the cost: the walls are vertical prisms taller than the robot, the
sonar rays are horizontal, and every collision shape of the URDF lies inside the body box's footprint.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "apply_sonar_noise",
    "apply_sonar_noise_numpy",
    "body_hits_boxes",
    "clearance_lookup",
    "disc_hits_boxes",
    "disc_hits_boxes_numpy",
    "footprint_hits_boxes",
    "footprint_hits_boxes_numpy",
    "macro_action_motion",
    "odometry_step",
    "ray_box_fractions",
    "ray_box_fractions_numpy",
    "sonar_cone_ranges",
    "sonar_cone_ranges_numpy",
    "sweep_free_fraction",
    "translation_stop_radius",
]


@njit(cache=True)
def ray_box_fractions(starts: np.ndarray, ends: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Fraction along each 2-D ray ``starts[k] -> ends[k]`` of its first entry into any box (1.0 if none).

    Args:
        starts: float64[n, 2] ray start points.
        ends: float64[n, 2] ray end points.
        boxes: float64[m, 4] boxes ``(x_min, y_min, x_max, y_max)``.

    A ray that starts inside a box does not hit that box (as in Bullet's ray test).
    """
    n = starts.shape[0]
    out = np.ones(n)
    for k in range(n):
        sx, sy = starts[k, 0], starts[k, 1]
        dx, dy = ends[k, 0] - sx, ends[k, 1] - sy
        best = 1.0
        for b in range(boxes.shape[0]):
            x0, y0, x1, y1 = boxes[b, 0], boxes[b, 1], boxes[b, 2], boxes[b, 3]
            if x0 <= sx <= x1 and y0 <= sy <= y1:
                continue
            t_in, t_out = 0.0, best
            if dx != 0.0:
                a, c = (x0 - sx) / dx, (x1 - sx) / dx
                if a > c:
                    a, c = c, a
                t_in, t_out = max(t_in, a), min(t_out, c)
            elif not (x0 <= sx <= x1):
                continue
            if dy != 0.0:
                a, c = (y0 - sy) / dy, (y1 - sy) / dy
                if a > c:
                    a, c = c, a
                t_in, t_out = max(t_in, a), min(t_out, c)
            elif not (y0 <= sy <= y1):
                continue
            if t_in <= t_out and t_in < best:
                best = t_in
        out[k] = best
    return out


def ray_box_fractions_numpy(starts: np.ndarray, ends: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Plain-numpy reference of :func:`ray_box_fractions` (vectorised slab test over rays x boxes)."""
    s = starts[:, None, :]
    d = (ends - starts)[:, None, :]
    lo, hi = boxes[None, :, :2], boxes[None, :, 2:]
    with np.errstate(divide="ignore", invalid="ignore"):
        a, c = (lo - s) / d, (hi - s) / d
    t0, t1 = np.minimum(a, c), np.maximum(a, c)
    parallel = d == 0.0
    inside_slab = (s >= lo) & (s <= hi)
    t0 = np.where(parallel, np.where(inside_slab, -np.inf, np.inf), t0)
    t1 = np.where(parallel, np.where(inside_slab, np.inf, -np.inf), t1)
    t_in = np.maximum(t0.max(axis=2), 0.0)
    t_out = np.minimum(t1.min(axis=2), 1.0)
    start_inside = inside_slab.all(axis=2)
    hit = (t_in <= t_out) & ~start_inside
    return np.where(hit, t_in, 1.0).min(axis=1, initial=1.0)


@njit(cache=True)
def sonar_cone_ranges(
    x: float,
    y: float,
    theta: float,
    starts_local: np.ndarray,
    dirs_local: np.ndarray,
    rays_per_cone: int,
    max_range: float,
    boxes: np.ndarray,
) -> np.ndarray:
    """Exact (noise-free) range of each sonar cone: the shortest of its rays, ``max_range`` if no echo.

    Args:
        x: robot x in the map frame, m.
        y: robot y in the map frame, m.
        theta: robot heading in the map frame, rad.
        starts_local: float64[n, 2] ray origins (sonar mounts) in the robot frame, cone by cone.
        dirs_local: float64[n, 2] unit ray directions in the robot frame.
        rays_per_cone: rays per cone (``n = cones * rays_per_cone``).
        max_range: ray length (m).
        boxes: float64[m, 4] wall boxes.
    """
    c, s = math.cos(theta), math.sin(theta)
    n = starts_local.shape[0]
    starts = np.empty((n, 2))
    ends = np.empty((n, 2))
    for k in range(n):
        lx, ly = starts_local[k, 0], starts_local[k, 1]
        starts[k, 0] = x + c * lx - s * ly
        starts[k, 1] = y + s * lx + c * ly
        ux, uy = dirs_local[k, 0], dirs_local[k, 1]
        ends[k, 0] = starts[k, 0] + max_range * (c * ux - s * uy)
        ends[k, 1] = starts[k, 1] + max_range * (s * ux + c * uy)
    frac = ray_box_fractions(starts, ends, boxes)
    cones = n // rays_per_cone
    out = np.empty(cones)
    for i in range(cones):
        m = 1.0
        for j in range(rays_per_cone):
            m = min(m, frac[i * rays_per_cone + j])
        out[i] = m * max_range
    return out


def sonar_cone_ranges_numpy(x, y, theta, starts_local, dirs_local, rays_per_cone, max_range, boxes) -> np.ndarray:
    """Plain-numpy reference of :func:`sonar_cone_ranges`."""
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, -s], [s, c]])
    starts = starts_local @ rot.T + np.array([x, y])
    ends = starts + max_range * (dirs_local @ rot.T)
    frac = ray_box_fractions_numpy(starts, ends, boxes)
    return frac.reshape(-1, rays_per_cone).min(axis=1) * max_range


@njit(cache=True)
def apply_sonar_noise(
    ranges: np.ndarray,
    normals: np.ndarray,
    uniforms: np.ndarray,
    noise_std: float,
    dropout_prob: float,
    min_range: float,
    max_range: float,
) -> np.ndarray:
    """Sonar readings from exact ranges (Gaussian noise on echoes, clipped to the range limits).

    No echo, or a dropout (``uniforms < dropout_prob``), reads ``max_range``.

    ``normals`` and ``uniforms`` are standard-normal and U(0, 1) draws, one per sonar.
    """
    out = np.empty(ranges.shape[0])
    for k in range(ranges.shape[0]):
        if ranges[k] >= max_range or uniforms[k] < dropout_prob:
            out[k] = max_range
        else:
            out[k] = min(max(ranges[k] + noise_std * normals[k], min_range), max_range)
    return out


def apply_sonar_noise_numpy(ranges, normals, uniforms, noise_std, dropout_prob, min_range, max_range) -> np.ndarray:
    """Plain-numpy reference of :func:`apply_sonar_noise`."""
    out = np.clip(ranges + noise_std * normals, min_range, max_range)
    out[(ranges >= max_range) | (uniforms < dropout_prob)] = max_range
    return out


@njit(cache=True)
def footprint_hits_boxes(
    x: float, y: float, theta: float, half_length: float, half_width: float, boxes: np.ndarray
) -> bool:
    """True if the robot footprint (a rectangle centred at ``(x, y)``, heading ``theta``) touches any box.

    Separating-axis test of the rotated rectangle against each axis-aligned box; touching counts as contact.
    """
    c, s = math.cos(theta), math.sin(theta)
    ac, as_ = abs(c), abs(s)
    ext_x = half_length * ac + half_width * as_  # half extents of the footprint along the world axes
    ext_y = half_length * as_ + half_width * ac
    for b in range(boxes.shape[0]):
        bx, by = 0.5 * (boxes[b, 2] - boxes[b, 0]), 0.5 * (boxes[b, 3] - boxes[b, 1])
        dx, dy = 0.5 * (boxes[b, 0] + boxes[b, 2]) - x, 0.5 * (boxes[b, 1] + boxes[b, 3]) - y
        if abs(dx) > bx + ext_x or abs(dy) > by + ext_y:
            continue
        if abs(dx * c + dy * s) > half_length + bx * ac + by * as_:
            continue
        if abs(-dx * s + dy * c) > half_width + bx * as_ + by * ac:
            continue
        return True
    return False


def footprint_hits_boxes_numpy(x, y, theta, half_length, half_width, boxes) -> bool:
    """Plain-numpy reference of :func:`footprint_hits_boxes`.

    Exact polygon overlap via shapely-free SAT on the corner points (both shapes' corners projected on the
    4 candidate axes).
    """
    c, s = math.cos(theta), math.sin(theta)
    corners = np.array(
        [[x + c * a - s * b, y + s * a + c * b] for a in (-half_length, half_length) for b in (-half_width, half_width)]
    )
    axes = np.array([[1.0, 0.0], [0.0, 1.0], [c, s], [-s, c]])
    for x0, y0, x1, y1 in boxes:
        box = np.array([[x0, y0], [x0, y1], [x1, y0], [x1, y1]])
        pr, pb_ = corners @ axes.T, box @ axes.T
        separated = (pr.max(axis=0) < pb_.min(axis=0)) | (pb_.max(axis=0) < pr.min(axis=0))
        if not separated.any():
            return True
    return False


@njit(cache=True)
def disc_hits_boxes(x: float, y: float, radius: float, boxes: np.ndarray) -> bool:
    """True if the disc of ``radius`` centred at ``(x, y)`` touches any axis-aligned box (touching counts)."""
    r2 = radius * radius
    for b in range(boxes.shape[0]):
        dx = max(boxes[b, 0] - x, 0.0, x - boxes[b, 2])
        dy = max(boxes[b, 1] - y, 0.0, y - boxes[b, 3])
        if dx * dx + dy * dy <= r2:
            return True
    return False


def disc_hits_boxes_numpy(x, y, radius, boxes) -> bool:
    """Plain-numpy reference of :func:`disc_hits_boxes`."""
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    dx = np.maximum.reduce([b[:, 0] - x, np.zeros(len(b)), x - b[:, 2]])
    dy = np.maximum.reduce([b[:, 1] - y, np.zeros(len(b)), y - b[:, 3]])
    return bool(np.any(dx * dx + dy * dy <= radius * radius))


@njit(cache=True)
def translation_stop_radius(
    x: float, y: float, half_length: float, half_width: float, turnable: bool, boxes: np.ndarray
) -> float:
    """Body radius that ends a translation started at ``(x, y)`` (``SimConfig.translation_stop``).

    ``turnable``: the circumscribed circle, so the robot stops while it can still turn in place; 0 (the
    rectangular footprint, stop at contact) for ``contact``, and also when the circle already touches a wall at
    the start (a pose placed there by hand), so such a robot can still move as with ``contact``.
    """
    circ = math.hypot(half_length, half_width)
    if not turnable or disc_hits_boxes(x, y, circ, boxes):
        return 0.0
    return circ


@njit(cache=True)
def body_hits_boxes(
    x: float, y: float, theta: float, half_length: float, half_width: float, radius: float, boxes: np.ndarray
) -> bool:
    """The footprint test (``radius <= 0``) or the disc test of ``radius`` (the turn-clear body, ``radius > 0``)."""
    if radius > 0.0:
        return disc_hits_boxes(x, y, radius, boxes)
    return footprint_hits_boxes(x, y, theta, half_length, half_width, boxes)


@njit(cache=True)
def sweep_free_fraction(
    x0: float,
    y0: float,
    t0: float,
    dx: float,
    dy: float,
    dtheta: float,
    n: int,
    length: float,
    tol: float,
    half_length: float,
    half_width: float,
    boxes: np.ndarray,
    radius: float = 0.0,
) -> float:
    """Largest fraction ``s`` of the motion ``pose(s) = (x0 + s dx, y0 + s dy, t0 + s dtheta)`` that is free.

    The body is the rectangular footprint, or with ``radius > 0`` the disc of that radius (a robot that keeps
    the clearance to turn in place). The path is checked at ``n`` equally spaced sub-steps; at the first
    contact the free fraction is found by bisection until the bracket is shorter than ``tol`` (in units of
    ``length``, the path length in metres). Returns 1.0 when the whole motion is free.
    """
    s_prev = 0.0
    for k in range(1, n + 1):
        s = k / n
        if body_hits_boxes(x0 + s * dx, y0 + s * dy, t0 + s * dtheta, half_length, half_width, radius, boxes):
            lo, hi = s_prev, s
            while (hi - lo) * length > tol:
                mid = 0.5 * (lo + hi)
                if body_hits_boxes(
                    x0 + mid * dx, y0 + mid * dy, t0 + mid * dtheta, half_length, half_width, radius, boxes
                ):
                    hi = mid
                else:
                    lo = mid
            return lo
        s_prev = s
    return 1.0


@njit(cache=True)
def clearance_lookup(
    x: float, y: float, clearance: np.ndarray, origin_x: float, origin_y: float, resolution: float
) -> float:
    """``World.clearance_at``: the clearance grid's lower bound at ``(x, y)``; -1 outside the grid."""
    j = math.floor((x - origin_x) / resolution)
    i = math.floor((y - origin_y) / resolution)
    if not (0 <= i < clearance.shape[0] and 0 <= j < clearance.shape[1]):
        return -1.0
    return clearance[i, j]


@njit(cache=True)
def macro_action_motion(
    x0: float,
    y0: float,
    t0: float,
    translation: float,
    distance: float,
    heading_error: float,
    turn: float,
    substep_distance: float,
    substep_angle: float,
    tol: float,
    half_length: float,
    half_width: float,
    stop_radius: float,
    clearance: np.ndarray,
    origin_x: float,
    origin_y: float,
    resolution: float,
    boxes: np.ndarray,
):
    """One kinematic macro-action: the motion ``pose(s) = (x0 + s dx, y0 + s dy, t0 + s dt)`` and its free part.

    ``translation`` is +1 (AHEAD) or -1 (BACK) for a move of ``distance`` metres with the heading drifting by
    ``heading_error`` (the move follows the mean heading), 0 for a turn of ``turn + heading_error`` radians.
    Translations sweep the footprint, or with ``stop_radius > 0`` the disc of that radius (``turnable``); a
    start whose clearance exceeds the whole sweep skips the test. The reference is the simulator's
    ``query_engine="pybullet"`` path (tests/sim: both engines give the same trajectories).

    Returns:
        ``(s_free, dx, dy, dt, length)``: the free fraction (1.0 when nothing is hit), the full motion and its
        path length in metres (the turn's is the arc of the circumscribed circle).
    """
    circ = math.hypot(half_length, half_width)
    if translation != 0.0:
        h = t0 + heading_error / 2
        dx, dy, dt = translation * distance * math.cos(h), translation * distance * math.sin(h), heading_error
        length, sweep, radius = distance, distance, stop_radius
        n = max(1, int(math.ceil(distance / substep_distance)))
    else:
        dx, dy, dt = 0.0, 0.0, turn + heading_error
        length, sweep, radius = abs(dt) * circ, 0.0, 0.0
        n = max(1, int(math.ceil(abs(dt) / substep_angle)))
    if clearance_lookup(x0, y0, clearance, origin_x, origin_y, resolution) > circ + sweep + 0.01:
        return 1.0, dx, dy, dt, length  # the whole motion stays clear of every wall
    s = sweep_free_fraction(
        x0,
        y0,
        t0,
        (x0 + dx) - x0,
        (y0 + dy) - y0,
        (t0 + dt) - t0,
        n,
        length,
        tol,
        half_length,
        half_width,
        boxes,
        radius,
    )
    return s, dx, dy, dt, length


@njit(cache=True)
def _wrap(a: float) -> float:
    """Wrap to (-pi, pi]: the jitted copy of :func:`haql_core.robot.wrap_angle`.

    Equal up to rounding, and at +-pi; kept in its atan2 form so that trajectories stay as they were
    (tests/sim/test_kernels_and_arena.py).
    """
    w = math.atan2(math.sin(a), math.cos(a))
    return w + 2.0 * math.pi if w <= -math.pi else w


@njit(cache=True)
def odometry_step(
    before: np.ndarray, after: np.ndarray, odom: np.ndarray, cov: np.ndarray, alphas: np.ndarray, z: np.ndarray
):
    """One dead-reckoning update: noisy increment of the true motion ``before -> after`` applied to ``odom``.

    The fused form of :func:`haql_sim.odometry.decompose_motion`, :func:`~haql_sim.odometry.sample_odometry`
    (with the standard-normal draws ``z[3]`` passed in), :func:`~haql_sim.odometry.compose` and
    :func:`~haql_sim.odometry.propagate_covariance` (Thrun et al. 2005, Table 5.6), which are its reference.
    Returns ``(new_odom[3], new_cov[3, 3])``; a zero motion leaves both unchanged.
    """
    x0, y0, t0 = before[0], before[1], before[2]
    dx, dy = after[0] - x0, after[1] - y0
    trans = math.sqrt(dx * dx + dy * dy)
    if trans < 1e-6:
        rot1, trans = 0.0, 0.0
        rot2 = _wrap(after[2] - t0)
    else:
        rot1 = _wrap(math.atan2(dy, dx) - t0)
        if abs(rot1) > math.pi / 2:
            rot1 = _wrap(rot1 - math.pi)
            trans = -trans
        rot2 = _wrap(after[2] - t0 - rot1)
    if rot1 == 0.0 and trans == 0.0 and rot2 == 0.0:
        return odom.copy(), cov.copy()
    a1, a2, a3, a4 = alphas[0], alphas[1], alphas[2], alphas[3]
    r1, t, r2 = rot1, trans, rot2
    v1 = a1 * r1 * r1 + a2 * t * t
    v2 = a3 * t * t + a4 * (r1 * r1 + r2 * r2)
    v3 = a1 * r2 * r2 + a2 * t * t
    r1 += math.sqrt(v1) * z[0]
    t += math.sqrt(v2) * z[1]
    r2 += math.sqrt(v3) * z[2]
    # covariance at the noisy increment (as propagate_covariance)
    m1 = a1 * r1 * r1 + a2 * t * t
    m2 = a3 * t * t + a4 * (r1 * r1 + r2 * r2)
    m3 = a1 * r2 * r2 + a2 * t * t
    h = odom[2] + r1
    c, s = math.cos(h), math.sin(h)
    ga, gb = -t * s, t * c
    xx, xy, xt = cov[0, 0], cov[0, 1], cov[0, 2]
    yy, yt, tt = cov[1, 1], cov[1, 2], cov[2, 2]
    r00, r01, r02 = xx + ga * xt, xy + ga * yt, xt + ga * tt
    r11, r12 = yy + gb * yt, yt + gb * tt
    new_cov = np.empty((3, 3))
    new_cov[0, 0] = r00 + ga * r02 + ga * ga * m1 + c * c * m2
    new_cov[0, 1] = new_cov[1, 0] = r01 + gb * r02 + ga * gb * m1 + c * s * m2
    new_cov[0, 2] = new_cov[2, 0] = r02 + ga * m1
    new_cov[1, 1] = r11 + gb * r12 + gb * gb * m1 + s * s * m2
    new_cov[1, 2] = new_cov[2, 1] = r12 + gb * m1
    new_cov[2, 2] = tt + m1 + m3
    new_odom = np.empty(3)
    new_odom[0] = odom[0] + t * c
    new_odom[1] = odom[1] + t * s
    new_odom[2] = _wrap(h + r2)
    return new_odom, new_cov


# ------------------------------------------------------------------------------------- optimum lattice
# Kernels of haql_sim.optimum: the noise-free macro-actions over a pose lattice (nodes at cell centres of a
# ``resolution`` grid, ``headings`` equally spaced headings). Their reference is the simulator itself:
# tests/sim replay the optimal paths with Simulator.execute and check the values against breadth-first
# searches over the exact poses on small maps.
GOAL_NODE = -1
"""Successor code of a lattice transition that ends inside the goal region."""
NO_NODE = -2
"""Successor code of a transition whose end has no collision-free node nearby (treated as staying put)."""


@njit(cache=True)
def noise_free_action(
    x: float,
    y: float,
    t: float,
    action: int,
    step_distance: float,
    turn_angle: float,
    substep_distance: float,
    substep_angle: float,
    tol: float,
    half_length: float,
    half_width: float,
    turnable: bool,
    clearance: np.ndarray,
    cox: float,
    coy: float,
    cres: float,
    boxes: np.ndarray,
):
    """End pose ``(x, y, theta)`` of a macro-action (0 AHEAD, 1 BACK, 2 TURN_LEFT, 3 TURN_RIGHT) without noise."""
    if action < 2:  # codes and signs of haql_core.robot.MacroAction (.translation, .rotation); tested to agree
        sign, turn = (1.0 if action == 0 else -1.0), 0.0
        radius = translation_stop_radius(x, y, half_length, half_width, turnable, boxes)
    else:
        sign, turn, radius = 0.0, (turn_angle if action == 2 else -turn_angle), 0.0
    s, dx, dy, dt, _ = macro_action_motion(
        x,
        y,
        t,
        sign,
        step_distance,
        0.0,
        turn,
        substep_distance,
        substep_angle,
        tol,
        half_length,
        half_width,
        radius,
        clearance,
        cox,
        coy,
        cres,
        boxes,
    )
    return x + s * dx, y + s * dy, _wrap(t + s * dt)


@njit(cache=True)
def lattice_node(
    x: float, y: float, t: float, nx: int, ny: int, nh: int, ox: float, oy: float, res: float, valid: np.ndarray
) -> int:
    """Nearest collision-free lattice node of a pose (among the 2 x 2 surrounding positions), or ``NO_NODE``."""
    k = int(round(t / (2.0 * math.pi / nh))) % nh
    fx, fy = (x - ox) / res - 0.5, (y - oy) / res - 0.5
    ix0, iy0 = int(math.floor(fx)), int(math.floor(fy))
    best, best_d = NO_NODE, 1e300
    for ix in (ix0, ix0 + 1):
        for iy in (iy0, iy0 + 1):
            if 0 <= ix < nx and 0 <= iy < ny and valid[iy, ix, k]:
                d = (ix - fx) ** 2 + (iy - fy) ** 2
                if d < best_d:
                    best, best_d = (iy * nx + ix) * nh + k, d
    return best


@njit(cache=True)
def lattice_transitions(
    nx: int,
    ny: int,
    nh: int,
    ox: float,
    oy: float,
    res: float,
    valid: np.ndarray,
    step_distance: float,
    turn_angle: float,
    substep_distance: float,
    substep_angle: float,
    tol: float,
    half_length: float,
    half_width: float,
    turnable: bool,
    clearance: np.ndarray,
    cox: float,
    coy: float,
    cres: float,
    boxes: np.ndarray,
    goal: np.ndarray,
) -> np.ndarray:
    """int32[nodes, 4]: successor node of every action from every valid node (``GOAL_NODE``, ``NO_NODE``)."""
    out = np.full((ny * nx * nh, 4), NO_NODE, dtype=np.int32)
    for iy in range(ny):
        for ix in range(nx):
            x, y = ox + (ix + 0.5) * res, oy + (iy + 0.5) * res
            for k in range(nh):
                if not valid[iy, ix, k]:
                    continue
                t = _wrap(k * 2.0 * math.pi / nh)
                node = (iy * nx + ix) * nh + k
                for a in range(4):
                    x1, y1, t1 = noise_free_action(
                        x,
                        y,
                        t,
                        a,
                        step_distance,
                        turn_angle,
                        substep_distance,
                        substep_angle,
                        tol,
                        half_length,
                        half_width,
                        turnable,
                        clearance,
                        cox,
                        coy,
                        cres,
                        boxes,
                    )
                    if goal[0] <= x1 <= goal[1] and goal[2] <= y1 <= goal[3]:
                        out[node, a] = GOAL_NODE
                    else:
                        out[node, a] = lattice_node(x1, y1, t1, nx, ny, nh, ox, oy, res, valid)
    return out


@njit(cache=True)
def lattice_values(succ: np.ndarray, unreachable: int) -> np.ndarray:
    """int32[nodes]: fewest actions to the goal (``unreachable`` where none), by Gauss-Seidel relaxation."""
    n = succ.shape[0]
    v = np.full(n, unreachable, dtype=np.int32)
    changed = True
    while changed:
        changed = False
        for s in range(n - 1, -1, -1):
            best = unreachable
            for a in range(4):
                j = succ[s, a]
                c = 0 if j == GOAL_NODE else (v[j] if j >= 0 else unreachable)
                if c < best:
                    best = c
            if best < unreachable and best + 1 < v[s]:
                v[s] = best + 1
                changed = True
    return v


@njit(cache=True)
def lattice_epsilon_greedy_steps(
    succ: np.ndarray, v: np.ndarray, unreachable: int, epsilon: float, tol: float, max_sweeps: int
) -> np.ndarray:
    """float64[nodes]: expected actions to the goal of the optimal policy run epsilon-greedily.

    With probability ``1 - epsilon`` the greedy action (the first with the smallest value), otherwise a uniformly
    random one of the four (Eq. (10)); a random action into a node with no route to the goal, or with no node,
    stays put. Policy evaluation by Gauss-Seidel sweeps until the largest change is below ``tol``.
    """
    n = succ.shape[0]
    t = np.zeros(n)
    for _ in range(max_sweeps):
        delta = 0.0
        for s in range(n - 1, -1, -1):
            if v[s] >= unreachable:
                continue
            best, total, g_val = unreachable + 1, 0.0, 0.0
            for a in range(4):
                j = succ[s, a]
                c = 0 if j == GOAL_NODE else (v[j] if j >= 0 else unreachable)
                val = 0.0 if j == GOAL_NODE else (t[j] if (j >= 0 and v[j] < unreachable) else t[s])
                total += val
                if c < best:  # the greedy action: the first with the smallest value
                    best, g_val = c, val
            new = 1.0 + (1.0 - epsilon) * g_val + epsilon * total / 4.0
            d = abs(new - t[s])
            if d > delta:
                delta = d
            t[s] = new
        if delta < tol:
            break
    return t
