"""The shared robot primitives of haql_core.robot: action signs, the one angle-wrap convention, yaw <-> quaternion."""

import math

import numpy as np
from haql_core.robot import MacroAction, Pose2D, quaternion_to_yaw, wrap_angle, yaw_to_quaternion


def _old_half_open(a):
    """The [-pi, pi) formula the learner used before (kept here to pin the equivalence)."""
    return (np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi


def test_action_codes_and_signs():
    assert [int(a) for a in MacroAction] == [0, 1, 2, 3]  # haql_msgs/srv/ExecuteAction codes
    assert [a.translation for a in MacroAction] == [1, -1, 0, 0]
    assert [a.rotation for a in MacroAction] == [0, 0, 1, -1]


def test_wrap_angle_is_minus_pi_exclusive_pi_inclusive():
    for a in (math.pi, -math.pi):
        assert wrap_angle(a) == math.pi
    assert wrap_angle(0.0) == 0.0 and wrap_angle(2 * math.pi) == 0.0
    assert math.isclose(wrap_angle(3.35), 3.35 - 2 * math.pi, abs_tol=1e-12)
    a = np.random.default_rng(0).uniform(-20, 20, 10_000)
    w = wrap_angle(a)
    assert np.all(w > -math.pi) and np.all(w <= math.pi)
    assert np.allclose(np.cos(w), np.cos(a)) and np.allclose(np.sin(w), np.sin(a))


def test_wrap_angle_scalar_and_array_agree_bit_for_bit():
    a = np.concatenate([np.random.default_rng(1).uniform(-10, 10, 2000), [math.pi, -math.pi, 0.0, 2 * math.pi]])
    assert isinstance(wrap_angle(1.0), float)
    assert np.array_equal(wrap_angle(a), np.array([wrap_angle(float(v)) for v in a]))


def test_wrap_angle_equals_the_half_open_formula_except_at_the_boundary():
    a = np.concatenate([np.random.default_rng(2).uniform(-10, 10, 20_000), np.arange(-8, 9) * (math.pi / 4)])
    new, old = wrap_angle(a), _old_half_open(a)
    boundary = np.fmod(a + math.pi, 2 * math.pi) == 0.0
    assert boundary.sum() >= 2  # -pi and pi are in the sample
    assert np.array_equal(new[~boundary], old[~boundary])
    assert np.all(new[boundary] == math.pi) and np.all(old[boundary] == -math.pi)


def test_yaw_quaternion_round_trip():
    for yaw in np.linspace(-math.pi, math.pi, 101):
        q = yaw_to_quaternion(float(yaw))
        assert math.isclose(sum(v * v for v in q), 1.0)
        assert math.isclose(quaternion_to_yaw(*q), yaw, abs_tol=1e-12) or abs(abs(yaw) - math.pi) < 1e-12


def test_pose2d_as_array():
    assert np.array_equal(Pose2D(1.0, 2.0, 0.5).as_array(), [1.0, 2.0, 0.5])
