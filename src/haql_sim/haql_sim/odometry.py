"""Dead-reckoning odometry with the odometry motion model of Thrun, Burgard & Fox (2005), Table 5.6.

The true motion between two poses is decomposed into ``(rot1, trans, rot2)``; the odometry increment is
that decomposition corrupted by zero-mean Gaussian noise whose variances are

    var(rot1)  = alpha1 * rot1**2 + alpha2 * trans**2
    var(trans) = alpha3 * trans**2 + alpha4 * (rot1**2 + rot2**2)
    var(rot2)  = alpha1 * rot2**2 + alpha2 * trans**2

(variance form, as in nav2/AMCL's ``alpha1..alpha4``). Backward motion is decomposed with a negative
``trans`` so that ``rot1`` stays small (the AMCL treatment), and pure rotations have ``rot1 = 0``.
The odometry pose accumulates the noisy increments, so it drifts from ground truth; its covariance is
propagated to first order (Jacobians of the composition) for ``nav_msgs/Odometry.pose.covariance``.
"""

from __future__ import annotations

import math

import numpy as np
from haql_core.robot import wrap_angle

__all__ = ["compose", "decompose_motion", "odometry_variances", "propagate_covariance", "sample_odometry"]

_MIN_TRANS = 1e-6


def decompose_motion(x0: float, y0: float, t0: float, x1: float, y1: float, t1: float) -> tuple[float, float, float]:
    """Return ``(rot1, trans, rot2)`` taking pose 0 to pose 1 (Table 5.6, lines 2-4; signed ``trans``)."""
    dx, dy = x1 - x0, y1 - y0
    trans = math.hypot(dx, dy)
    if trans < _MIN_TRANS:
        return 0.0, 0.0, wrap_angle(t1 - t0)
    rot1 = wrap_angle(math.atan2(dy, dx) - t0)
    if abs(rot1) > math.pi / 2:  # backward motion: keep rot1 small, translate with a negative sign
        rot1 = wrap_angle(rot1 - math.pi)
        trans = -trans
    rot2 = wrap_angle(t1 - t0 - rot1)
    return rot1, trans, rot2


def odometry_variances(rot1: float, trans: float, rot2: float, alphas) -> tuple[float, float, float]:
    """Return the noise variances of ``(rot1, trans, rot2)`` for ``alphas = (alpha1, .., alpha4)`` (Table 5.6)."""
    a1, a2, a3, a4 = alphas
    t2 = trans * trans
    return (
        a1 * rot1 * rot1 + a2 * t2,
        a3 * t2 + a4 * (rot1 * rot1 + rot2 * rot2),
        a1 * rot2 * rot2 + a2 * t2,
    )


def sample_odometry(motion: tuple[float, float, float], alphas, rng: np.random.Generator) -> tuple[float, float, float]:
    """Sample a noisy odometry increment ``(rot1, trans, rot2)`` for a true ``motion`` (Table 5.6, lines 5-7)."""
    var = odometry_variances(*motion, alphas)
    z = rng.standard_normal(3)
    return (
        motion[0] + math.sqrt(var[0]) * z[0],
        motion[1] + math.sqrt(var[1]) * z[1],
        motion[2] + math.sqrt(var[2]) * z[2],
    )


def compose(x: float, y: float, t: float, increment: tuple[float, float, float]) -> tuple[float, float, float]:
    """Apply an increment ``(rot1, trans, rot2)`` to a pose (Table 5.6, lines 8-10)."""
    rot1, trans, rot2 = increment
    h = t + rot1
    return x + trans * math.cos(h), y + trans * math.sin(h), wrap_angle(h + rot2)


def propagate_covariance(cov: np.ndarray, theta: float, increment, alphas) -> np.ndarray:
    """First-order covariance of the pose after :func:`compose` (``cov`` is 3x3 over x, y, theta).

    ``G cov G^T + V M V^T`` with ``G``, ``V`` the Jacobians of :func:`compose` with respect to the pose and
    to ``(rot1, trans, rot2)`` and ``M`` the diagonal of :func:`odometry_variances`; written out in scalars
    (a hot path: one call per action).
    """
    rot1, trans, rot2 = increment
    h = theta + rot1
    c, s = math.cos(h), math.sin(h)
    a, b = -trans * s, trans * c
    m1, m2, m3 = odometry_variances(rot1, trans, rot2, alphas)
    xx, xy, xt = cov[0, 0], cov[0, 1], cov[0, 2]
    yy, yt, tt = cov[1, 1], cov[1, 2], cov[2, 2]
    r00, r01, r02 = xx + a * xt, xy + a * yt, xt + a * tt
    r11, r12 = yy + b * yt, yt + b * tt
    nxx = r00 + a * r02 + a * a * m1 + c * c * m2
    nxy = r01 + b * r02 + a * b * m1 + c * s * m2
    nxt = r02 + a * m1
    nyy = r11 + b * r12 + b * b * m1 + s * s * m2
    nyt = r12 + b * m1
    ntt = tt + m1 + m3
    return np.array([[nxx, nxy, nxt], [nxy, nyy, nyt], [nxt, nyt, ntt]])
