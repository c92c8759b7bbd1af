"""Per-episode statistics of learning curves: mean, standard deviation, confidence intervals, Student's t.

Bianchi et al. (2008), Sec. 6.2.1-6.2.3 validate HAQL against Q-learning with "the Student T-test
(Spiegel, 1975)" computed for every episode over the training sessions (Figs 12, 16, 18). This module does
that for any pair of arrays shaped ``(sessions, episodes)`` (grid worlds here, robot runs later):

* :func:`describe` -- per-episode mean, sample standard deviation (``ddof=1``) and a two-sided confidence
  interval of the mean from the t distribution with ``n - 1`` degrees of freedom.
* :func:`student_t_test` -- per-episode two-sample **Student's t-test with pooled variance** (the classic
  test of Spiegel (1975), not Welch's), two-sided: ``scipy.stats.ttest_ind(a, b, axis=0, equal_var=True)``.
* :func:`significance_bound` -- the critical ``|T|`` of that test for a significance level (the horizontal
  bound lines of Figs 12, 16, 18).

Episodes where both samples have zero variance are handled explicitly instead of returning NaN: equal
means give ``t = 0, p = 1``; different means give ``t = +-inf, p = 0`` (the difference is certain).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats as _sps

__all__ = [
    "EpisodeStats",
    "TTestResult",
    "describe",
    "significance_bound",
    "student_t_test",
]

T_TEST_NAME = "Student's two-sample t-test, pooled variance, two-sided (scipy.stats.ttest_ind, equal_var=True)"
"""Human-readable name of the test, for reports and figure captions."""


@dataclass(frozen=True)
class EpisodeStats:
    """Per-episode summary of a ``(sessions, episodes)`` array.

    Attributes:
        n: number of sessions (rows).
        mean: float64[episodes], mean over sessions.
        std: float64[episodes], sample standard deviation (ddof=1; 0 when n == 1).
        ci_low: float64[episodes], lower end of the two-sided ``confidence`` interval of the mean.
        ci_high: float64[episodes], upper end of that interval.
        confidence: confidence level of the interval, e.g. 0.95.
    """

    n: int
    mean: np.ndarray
    std: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray
    confidence: float


@dataclass(frozen=True)
class TTestResult:
    """Per-episode two-sample t-test.

    Attributes:
        t: float64[episodes], t statistic of ``a - b`` (positive when ``a`` has the larger mean).
        p: float64[episodes], two-sided p-value.
        df: degrees of freedom, ``n_a + n_b - 2``.
    """

    t: np.ndarray
    p: np.ndarray
    df: int


def _as_sessions_by_episodes(x: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(f"{name} must be a non-empty array (sessions, episodes), got shape {np.shape(x)}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains non-finite values")
    return a


def describe(x: np.ndarray, confidence: float = 0.95) -> EpisodeStats:
    """Per-episode mean, standard deviation and confidence interval of the mean.

    Args:
        x: array (sessions, episodes); a 1-D array is one episode of many sessions.
        confidence: two-sided confidence level of the interval, in (0, 1).

    Returns:
        EpisodeStats. The interval is ``mean +- t_{(1+confidence)/2, n-1} * std / sqrt(n)``; with a single
        session it degenerates to the mean.
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    a = _as_sessions_by_episodes(x, "x")
    n = a.shape[0]
    mean = a.mean(axis=0)
    if n > 1:
        std = a.std(axis=0, ddof=1)
        half = _sps.t.ppf(0.5 + confidence / 2.0, n - 1) * std / np.sqrt(n)
    else:
        std = np.zeros_like(mean)
        half = np.zeros_like(mean)
    return EpisodeStats(n=n, mean=mean, std=std, ci_low=mean - half, ci_high=mean + half, confidence=confidence)


def student_t_test(a: np.ndarray, b: np.ndarray) -> TTestResult:
    """Per-episode two-sided Student's t-test (pooled variance) between two sets of sessions.

    Args:
        a: array (sessions_a, episodes), e.g. Q-learning steps to goal.
        b: array (sessions_b, episodes), e.g. HAQL steps to goal; same number of episodes.

    Returns:
        TTestResult with ``t`` of ``mean(a) - mean(b)``: positive where ``b`` needs fewer steps.
    """
    xa = _as_sessions_by_episodes(a, "a")
    xb = _as_sessions_by_episodes(b, "b")
    if xa.shape[1] != xb.shape[1]:
        raise ValueError(f"a and b must have the same number of episodes, got {xa.shape[1]} and {xb.shape[1]}")
    df = xa.shape[0] + xb.shape[0] - 2
    if df < 1:
        raise ValueError("the t-test needs at least 3 sessions in total")
    diff = xa.mean(axis=0) - xb.mean(axis=0)
    pooled_ss = ((xa - xa.mean(axis=0)) ** 2).sum(axis=0) + ((xb - xb.mean(axis=0)) ** 2).sum(axis=0)
    degenerate = pooled_ss == 0.0
    t = np.empty(xa.shape[1])
    p = np.empty(xa.shape[1])
    ok = ~degenerate
    if ok.any():
        res = _sps.ttest_ind(xa[:, ok], xb[:, ok], axis=0, equal_var=True)
        t[ok] = res.statistic
        p[ok] = res.pvalue
    if degenerate.any():
        d = diff[degenerate]
        t[degenerate] = np.where(d == 0.0, 0.0, np.copysign(np.inf, d))
        p[degenerate] = np.where(d == 0.0, 1.0, 0.0)
    return TTestResult(t=t, p=p, df=df)


def significance_bound(level: float, df: int) -> float:
    """Critical ``|T|`` of the two-sided test: ``|T|`` above it rejects equal means at ``level``.

    Args:
        level: significance level, e.g. 0.0001 for the paper's "0.01%" bound (Fig 12), 0.05 for 95 %.
        df: degrees of freedom of the test (``n_a + n_b - 2``).
    """
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    return float(_sps.t.ppf(1.0 - level / 2.0, df))
