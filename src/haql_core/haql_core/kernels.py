"""Compiled (numba, ``cache=True``) episode loops for Q-learning, SARSA, HAQL and HA-SARSA.

One kernel, :func:`run_episodes_kernel`, runs whole episodes on precomputed ``next_state[S, 4]`` tables:
Q-learning update of Bianchi et al. (2008), Eq. (4) (SARSA: Eq. (5)); action choice by the HAL rule with
⋈ = sum and ξ = β = 1, i.e. Eq. (10); optional per-selection heuristic update of Table II with Eq. (11).
Every move is recorded for "Structure from Exploration" (Sec. 4.1): visits per state, attempts and failures
per (state, action).

The readable per-step twin is :class:`haql_core.agents.TabularAgent` driven by
:class:`haql_core.agents.StepwiseGridRunner`; both consume the same xorshift64* stream
(:mod:`haql_core.rng`) in the same order, and ``tests/core/test_kernels.py`` checks identical trajectories.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "ALGO_Q",
    "ALGO_SARSA",
    "epsilon_threshold",
    "next_u64",
    "run_episodes_kernel",
]

ALGO_Q = 0
ALGO_SARSA = 1

_S12 = np.uint64(12)
_S25 = np.uint64(25)
_S27 = np.uint64(27)
_S11 = np.uint64(11)
_S32 = np.uint64(32)
_S62 = np.uint64(62)
_MULT = np.uint64(0x2545F4914F6CDD1D)


@njit(cache=True)
def next_u64(st):
    """xorshift64*: advance ``st[0]`` (uint64) and return the next output (array form, for tests)."""
    x = _xs_step(st[0])
    st[0] = x
    return x * _MULT


# The helpers below take and return *scalars* only (the generator state travels as a uint64 local), so the
# compiled loop has no array reference counting in it.
@njit(cache=True, inline="always")
def _xs_step(x):
    """One xorshift64 state transition (the output is ``x * _MULT``)."""
    x ^= x >> _S12
    x ^= x << _S25
    x ^= x >> _S27
    return x


def epsilon_threshold(epsilon: float) -> np.uint64:
    """Integer form of the exploration test: explore iff ``(u64 >> 11) < floor(ε 2**53)``."""
    return np.uint64(int(epsilon * 9007199254740992.0))


@njit(cache=True, inline="always")
def _randint(x, n):
    """(value in [0, n), new state): multiply-shift of the high 32 output bits."""
    x = _xs_step(x)
    return np.int64((((x * _MULT) >> _S32) * np.uint64(n)) >> _S32), x


def _tie_tables():
    count = np.zeros(16, dtype=np.int64)
    kth = np.zeros((16, 4), dtype=np.int64)
    for mask in range(16):
        bits = [a for a in range(4) if mask >> a & 1]
        count[mask] = len(bits)
        for k, a in enumerate(bits):
            kth[mask, k] = a
    return count, kth


#: For a 4-bit mask of tied actions: how many are tied, and the k-th tied action.
_TIE_COUNT, _TIE_KTH = _tie_tables()


@njit(cache=True, inline="always")
def _choose(x, eps_threshold, v0, v1, v2, v3):
    """ε-greedy HAL choice, Eq. (10), on the four values ``Q(s,·) + H(s,·)``; returns (action, new state).

    Explore iff ``(u64 >> 11) < eps_threshold`` (``uniform < ε`` in integers) and then take the top two bits of
    the next output; otherwise argmax with ties broken by one ``randint(#ties)`` draw (no draw without a tie).
    """
    x = _xs_step(x)
    if ((x * _MULT) >> _S11) < eps_threshold:
        x = _xs_step(x)
        return np.int64((x * _MULT) >> _S62), x
    m = max(max(v0, v1), max(v2, v3))
    mask = np.int64(v0 == m) | (np.int64(v1 == m) << 1) | (np.int64(v2 == m) << 2) | (np.int64(v3 == m) << 3)
    n = _TIE_COUNT[mask]
    if n == 1:
        return _TIE_KTH[mask, 0], x
    k, x = _randint(x, n)
    return _TIE_KTH[mask, k], x


@njit(cache=True)
def run_episodes_kernel(
    next_state,
    is_goal,
    start_states,
    Q,
    H,
    policy,
    rng,
    visits,
    tried,
    failed,
    n_episodes,
    algo,
    use_h,
    every_step,
    alpha,
    gamma,
    eps_threshold,
    eta,
    goal_reward,
    step_reward,
    max_steps,
    out_steps,
    out_truncated,
):
    """Run ``n_episodes`` episodes in place (Q, H, rng, structure counters are updated).

    Args:
        next_state: int32[S, 4] successor table.
        is_goal: bool[S], terminal states.
        start_states: int32[n] start cells (drawn uniformly).
        Q: float64[S, 4] action values.
        H: float64[S, 4] heuristic values.
        policy: int8[S] heuristic policy π^H (-1 = none), used when ``every_step``.
        rng: uint64[1] xorshift64* state.
        visits: int64[S] occupation counts.
        tried: int64[S, 4] executed moves.
        failed: int64[S, 4] moves that left the agent in place.
        n_episodes: number of episodes to run.
        algo: ``ALGO_Q`` (Eq. (4)) or ``ALGO_SARSA`` (Eq. (5)).
        use_h: choose with Q + H (Eq. (10)) instead of Q.
        every_step: recompute H(s,·) by Eq. (11) at each selection (before the exploration test).
        alpha: α of Eq. (4).
        gamma: γ of Eq. (4).
        eps_threshold: uint64, ``epsilon_threshold(ε)``.
        eta: η of Eq. (11).
        goal_reward: reward on entering a goal.
        step_reward: reward of every other step.
        max_steps: per-episode cap (0 = none).
        out_steps: int64[n] steps per episode (output).
        out_truncated: bool[n] truncated episodes (output).

    Returns:
        Total number of environment steps.
    """
    n_start = start_states.shape[0]
    total = 0
    sarsa = algo == ALGO_SARSA
    x = rng[0]
    for ep in range(n_episodes):
        k, x = _randint(x, n_start)
        s = np.int64(start_states[k])
        visits[s] += 1
        steps = 0
        truncated = False
        a = np.int64(0)
        if sarsa:
            # --- selection at s (same block as below) ---
            # The selection block stands three times on purpose: as one @njit helper (inlined or not) the kernel
            # measured 2.5x slower (haql-grid bench: 17-21 M vs 42-57 M env-steps per CPU-second, same load).
            if every_step and policy[s] >= 0:
                m = max(max(Q[s, 0], Q[s, 1]), max(Q[s, 2], Q[s, 3]))
                p = policy[s]
                H[s, 0] = 0.0
                H[s, 1] = 0.0
                H[s, 2] = 0.0
                H[s, 3] = 0.0
                H[s, p] = m - Q[s, p] + eta
            if use_h:
                a, x = _choose(
                    x,
                    eps_threshold,
                    Q[s, 0] + H[s, 0],
                    Q[s, 1] + H[s, 1],
                    Q[s, 2] + H[s, 2],
                    Q[s, 3] + H[s, 3],
                )
            else:
                a, x = _choose(x, eps_threshold, Q[s, 0], Q[s, 1], Q[s, 2], Q[s, 3])
        while True:
            if not sarsa:
                # Table II: select a by Eq. (10); "update H" (Eq. (11)) first when every_step.
                if every_step and policy[s] >= 0:
                    m = max(max(Q[s, 0], Q[s, 1]), max(Q[s, 2], Q[s, 3]))
                    p = policy[s]
                    H[s, 0] = 0.0
                    H[s, 1] = 0.0
                    H[s, 2] = 0.0
                    H[s, 3] = 0.0
                    H[s, p] = m - Q[s, p] + eta
                if use_h:
                    a, x = _choose(
                        x,
                        eps_threshold,
                        Q[s, 0] + H[s, 0],
                        Q[s, 1] + H[s, 1],
                        Q[s, 2] + H[s, 2],
                        Q[s, 3] + H[s, 3],
                    )
                else:
                    a, x = _choose(x, eps_threshold, Q[s, 0], Q[s, 1], Q[s, 2], Q[s, 3])
            s2 = np.int64(next_state[s, a])
            tried[s, a] += 1
            failed[s, a] += s2 == s
            visits[s2] += 1
            steps += 1
            if is_goal[s2]:
                Q[s, a] += alpha * (goal_reward - Q[s, a])
                break
            if sarsa:
                # --- selection at s2 (same block as above) ---
                if every_step and policy[s2] >= 0:
                    m = max(max(Q[s2, 0], Q[s2, 1]), max(Q[s2, 2], Q[s2, 3]))
                    p = policy[s2]
                    H[s2, 0] = 0.0
                    H[s2, 1] = 0.0
                    H[s2, 2] = 0.0
                    H[s2, 3] = 0.0
                    H[s2, p] = m - Q[s2, p] + eta
                if use_h:
                    a2, x = _choose(
                        x,
                        eps_threshold,
                        Q[s2, 0] + H[s2, 0],
                        Q[s2, 1] + H[s2, 1],
                        Q[s2, 2] + H[s2, 2],
                        Q[s2, 3] + H[s2, 3],
                    )
                else:
                    a2, x = _choose(x, eps_threshold, Q[s2, 0], Q[s2, 1], Q[s2, 2], Q[s2, 3])
                target = step_reward + gamma * Q[s2, a2]
                Q[s, a] += alpha * (target - Q[s, a])
                a = a2
            else:
                m = max(max(Q[s2, 0], Q[s2, 1]), max(Q[s2, 2], Q[s2, 3]))
                Q[s, a] += alpha * (step_reward + gamma * m - Q[s, a])
            s = s2
            if max_steps > 0 and steps >= max_steps:
                truncated = True
                break
        out_steps[ep] = steps
        out_truncated[ep] = truncated
        total += steps
    rng[0] = x
    return total
