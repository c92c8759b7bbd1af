"""haql_core.stats against hand-computed values (per-episode mean/std/CI, Student's t, bounds)."""

import math

import numpy as np
import pytest
from scipy import stats as sps

from haql_core import stats

T975_DF2 = 4.302652729911275  # t_{0.975, 2}, from tables


def test_describe_matches_hand_computation():
    x = np.array([[1, 2], [3, 4], [5, 9]])
    d = stats.describe(x)
    assert d.n == 3
    np.testing.assert_allclose(d.mean, [3.0, 5.0])
    np.testing.assert_allclose(d.std, [2.0, math.sqrt(13.0)])  # ((2^2+0+2^2)/2, (3^2+1+4^2)/2)
    half = T975_DF2 * np.array([2.0, math.sqrt(13.0)]) / math.sqrt(3.0)
    np.testing.assert_allclose(d.ci_low, d.mean - half)
    np.testing.assert_allclose(d.ci_high, d.mean + half)


def test_describe_single_session_and_other_confidence():
    d = stats.describe(np.array([[4.0, 7.0]]))
    np.testing.assert_array_equal(d.std, [0.0, 0.0])
    np.testing.assert_array_equal(d.ci_low, d.mean)
    d99 = stats.describe(np.array([[1.0], [3.0], [5.0]]), confidence=0.99)
    d95 = stats.describe(np.array([[1.0], [3.0], [5.0]]), confidence=0.95)
    assert d99.ci_high[0] > d95.ci_high[0]


def test_student_t_is_pooled_not_welch():
    a = np.array([1.0, 2.0, 3.0])
    b = np.array([4.0, 5.0, 6.0])
    r = stats.student_t_test(a[:, None], b[:, None])
    # diff -3, pooled variance (2 + 2) / 4 = 1, se = sqrt(2/3)
    assert r.t[0] == pytest.approx(-3.0 / math.sqrt(2.0 / 3.0))
    assert r.df == 4
    assert r.p[0] == pytest.approx(2 * sps.t.sf(3.0 / math.sqrt(2.0 / 3.0), 4))
    # Unequal sizes and variances: pooled and Welch differ; we must give the pooled value.
    a = np.array([1.0, 2.0, 3.0, 4.0, 10.0])
    b = np.array([2.0, 3.0])
    sp2 = (((a - a.mean()) ** 2).sum() + ((b - b.mean()) ** 2).sum()) / (a.size + b.size - 2)
    t_pooled = (a.mean() - b.mean()) / math.sqrt(sp2 * (1 / a.size + 1 / b.size))
    t_welch = (a.mean() - b.mean()) / math.sqrt(a.var(ddof=1) / a.size + b.var(ddof=1) / b.size)
    r = stats.student_t_test(a[:, None], b[:, None])
    assert r.t[0] == pytest.approx(t_pooled)
    assert abs(r.t[0] - t_welch) > 0.1


def test_student_t_per_episode_and_sign():
    rng = np.random.default_rng(0)
    q = rng.normal(100, 5, size=(30, 4))
    h = rng.normal(50, 5, size=(30, 4))
    r = stats.student_t_test(q, h)
    assert r.t.shape == (4,) and np.all(r.t > 0) and np.all(r.p < 1e-10)
    for e in range(4):
        ref = sps.ttest_ind(q[:, e], h[:, e])
        assert r.t[e] == pytest.approx(ref.statistic)


def test_zero_variance_episodes_are_explicit():
    a = np.array([[5.0, 5.0], [5.0, 5.0]])
    b = np.array([[5.0, 3.0], [5.0, 3.0]])
    r = stats.student_t_test(a, b)
    assert r.t[0] == 0.0 and r.p[0] == 1.0
    assert r.t[1] == math.inf and r.p[1] == 0.0


def test_significance_bound_hand_values():
    assert stats.significance_bound(0.05, 58) == pytest.approx(2.0017, abs=1e-4)
    assert stats.significance_bound(0.01, 58) == pytest.approx(2.6633, abs=1e-4)
    assert stats.significance_bound(0.0001, 538) > stats.significance_bound(0.01, 538)


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="same number of episodes"):
        stats.student_t_test(np.ones((3, 2)), np.ones((3, 3)))
    with pytest.raises(ValueError, match="non-finite"):
        stats.describe(np.array([[1.0], [np.nan]]))
    with pytest.raises(ValueError, match="confidence"):
        stats.describe(np.ones((2, 2)), confidence=1.5)
    with pytest.raises(ValueError, match="at least 3"):
        stats.student_t_test(np.ones((1, 2)), np.ones((1, 2)))
