"""Dynamic programming on a known grid world: policy iteration and value iteration (Sec. 6, Fig. 4).

Both return the optimal values and *all* equally good actions of every state (the double arrows of Fig. 4).
The model is the deterministic grid world of Sec. 6: reward ``goal_reward`` on entering a goal, ``step_reward``
otherwise, goals terminal. Policy evaluation solves the linear system exactly (scipy.sparse), so the paper's
811 s for the 25 x 25 map becomes milliseconds.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .gridworld import GridWorld

__all__ = ["OptimalPolicy", "action_values", "policy_iteration", "value_iteration"]


@dataclass(frozen=True)
class OptimalPolicy:
    """Result of dynamic programming.

    Attributes:
        values: float64[S], V*(s) (0 at goals and walls).
        q: float64[S, 4], Q*(s, a) = r(s, a) + γ V*(s').
        best_actions: bool[S, 4], every action within ``tol`` of the best (all False at goals and walls).
        policy: int8[S], one optimal action (first in N, S, E, W order), -1 at goals/walls.
        iterations: number of policy-improvement (or value-iteration) sweeps.
        seconds: wall time.
    """

    values: np.ndarray
    q: np.ndarray
    best_actions: np.ndarray
    policy: np.ndarray
    iterations: int
    seconds: float


def _rewards(world: GridWorld, goal_reward: float, step_reward: float) -> np.ndarray:
    return np.where(world.is_goal[world.next_state], goal_reward, step_reward)


def action_values(
    world: GridWorld,
    V: np.ndarray,
    gamma: float,
    goal_reward: float,
    step_reward: float,
) -> np.ndarray:
    """Q(s, a) = r(s, a) + γ V(s') for the deterministic model (Eq. (3))."""
    return _rewards(world, goal_reward, step_reward) + gamma * V[world.next_state]


def _result(world, V, gamma, goal_reward, step_reward, iterations, t0, tol) -> OptimalPolicy:
    q = action_values(world, V, gamma, goal_reward, step_reward)
    active = world.is_free & ~world.is_goal
    best = (q >= q.max(axis=1, keepdims=True) - tol) & active[:, None]
    policy = np.where(active, np.argmax(q, axis=1), -1).astype(np.int8)
    V = np.where(active, V, 0.0)
    return OptimalPolicy(V, q, best, policy, iterations, time.perf_counter() - t0)


def policy_iteration(
    world: GridWorld,
    gamma: float = 0.99,
    goal_reward: float = 10.0,
    step_reward: float = -1.0,
    tol: float = 1e-9,
    max_iterations: int = 10_000,
) -> OptimalPolicy:
    """Policy iteration (Bertsekas, 1987) as used for Fig. 4 of Bianchi et al. (2008), Sec. 6.

    Starts from "always N", evaluates each policy exactly by solving ``(I - γ P_π) V = r_π`` over the
    non-terminal states, improves greedily (keeping the current action on ties, so it terminates) and stops
    when the policy is stable. Returns all equally good actions (within ``tol``).
    """
    t0 = time.perf_counter()
    S = world.n_states
    ns = world.next_state
    R = _rewards(world, goal_reward, step_reward)
    active = world.is_free & ~world.is_goal
    idx = np.flatnonzero(active)
    pol = np.zeros(S, dtype=np.int64)
    V = np.zeros(S)
    it = 0
    for it in range(1, max_iterations + 1):  # noqa: B007 (the final count is returned)
        succ = ns[idx, pol[idx]]
        keep = active[succ]  # goals / walls have V = 0
        pos = np.full(S, -1)
        pos[idx] = np.arange(idx.size)
        P = sp.csr_matrix(
            (np.full(int(keep.sum()), gamma), (np.flatnonzero(keep), pos[succ[keep]])),
            shape=(idx.size, idx.size),
        )
        A = sp.identity(idx.size, format="csr") - P
        V = np.zeros(S)
        V[idx] = spla.spsolve(A.tocsc(), R[idx, pol[idx]])
        q = R + gamma * V[ns]
        best = q.max(axis=1)
        cur = q[np.arange(S), pol]
        improve = active & (cur < best - tol)
        if not improve.any():
            break
        pol[improve] = np.argmax(q[improve], axis=1)
    return _result(world, V, gamma, goal_reward, step_reward, it, t0, max(tol, 1e-9) * 10)


def value_iteration(
    world: GridWorld,
    gamma: float = 0.99,
    goal_reward: float = 10.0,
    step_reward: float = -1.0,
    tol: float = 1e-10,
    max_iterations: int = 100_000,
) -> OptimalPolicy:
    """Value iteration: ``V(s) <- max_a r(s,a) + γ V(s')`` until the largest change is below ``tol``."""
    t0 = time.perf_counter()
    ns = world.next_state
    R = _rewards(world, goal_reward, step_reward)
    active = world.is_free & ~world.is_goal
    V = np.zeros(world.n_states)
    it = 0
    for it in range(1, max_iterations + 1):  # noqa: B007 (the final count is returned)
        Vn = np.where(active, (R + gamma * V[ns]).max(axis=1), 0.0)
        delta = np.abs(Vn - V).max()
        V = Vn
        if delta < tol:
            break
    return _result(world, V, gamma, goal_reward, step_reward, it, t0, 1e-7)
