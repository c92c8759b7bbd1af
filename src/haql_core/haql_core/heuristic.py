"""Heuristics of Bianchi et al. (2008).

Heuristic Backpropagation (Sec. 4.2), the heuristic function (Eqs. (9), (11), (12)) and the generic HAL action
rule (Eq. (8)).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .gridworld import GridWorld
from .structure import MapSketch, StructureRecord

__all__ = [
    "COMBINE",
    "HeuristicPolicy",
    "hal_action_values",
    "hal_select_action",
    "heuristic_backpropagation",
    "heuristic_backpropagation_weighted",
    "heuristic_values",
]


@dataclass(frozen=True)
class HeuristicPolicy:
    """Result of Heuristic Backpropagation (Sec. 4.2, Figs. 6-9).

    Attributes:
        policy: int8[S], π^H(s): one action leading one step closer to a goal; -1 for goals and unreached states.
        iteration: int32[S], the backpropagation iteration at which s was reached (0 for goals, -1 unreached).
        actions: bool[S, 4], all equally good actions of each state (every action reaching iteration k-1).
        goal_states: int64[k], the final states propagation started from.
    """

    policy: np.ndarray
    iteration: np.ndarray
    actions: np.ndarray
    goal_states: np.ndarray

    @property
    def n_iterations(self) -> int:
        """Number of iterations until no new state was reached (71 for Fig. 8-a in the paper)."""
        return int(self.iteration.max(initial=0))

    def up_to(self, k: int) -> np.ndarray:
        """int8[S]: the policy as it was after iteration ``k`` (the wavefront of Figs. 6-7)."""
        pol = self.policy.copy()
        pol[(self.iteration > k) | (self.iteration < 0)] = -1
        return pol


def heuristic_backpropagation(
    model, goal_states, known=None, rng: np.random.Generator | None = None
) -> HeuristicPolicy:
    """Heuristic Backpropagation, Bianchi et al. (2008), Sec. 4.2 (dynamic programming backwards from goals).

    Starting from the set of final states (iteration 0), iteration k defines the heuristic for every known
    predecessor of a state defined at iteration k-1; it stops when no new state is reached. Only the known
    structure is used: unknown states get no heuristic (policy -1, iteration -1).

    Args:
        model: a :class:`StructureRecord` (its :meth:`~StructureRecord.sketch` is used), a :class:`MapSketch`,
            a :class:`GridWorld` (full knowledge), or a ``known_next_state`` int[S, 4] table.
        goal_states: state indices or bool[S] mask of final states (any number); always treated as known.
        known: optional bool[S] of usable states (only with a raw table; default all).
        rng: if given, π^H picks uniformly among the equally good actions; otherwise the first in N, S, E, W order
            (the paper keeps "only one action of all equally good actions", Sec. 6.1.2).

    Returns:
        The heuristic policy π^H and the iteration at which every state was reached.
    """
    goals = np.asarray(goal_states)
    if isinstance(model, StructureRecord):
        gl = np.flatnonzero(goals.ravel()) if goals.dtype == bool else goals
        model = model.sketch(extra_known=gl)
    if isinstance(model, MapSketch):
        ns, kn = model.next_state, model.known
    elif isinstance(model, GridWorld):
        ns, kn = model.next_state, model.is_free
    else:
        ns = np.asarray(model)
        kn = np.ones(ns.shape[0], dtype=bool) if known is None else np.asarray(known, dtype=bool)
    S = ns.shape[0]
    if ns.ndim != 2 or ns.shape[1] != 4:
        raise ValueError("known_next_state must have shape (S, 4)")
    goal_idx = np.flatnonzero(goals.ravel()) if goals.dtype == bool else goals.astype(np.int64).ravel()
    if goal_idx.size == 0:
        raise ValueError("heuristic backpropagation needs at least one goal state")
    if goal_idx.min() < 0 or goal_idx.max() >= S:
        raise ValueError("goal state index out of range")
    kn = kn.copy()
    kn[goal_idx] = True
    iteration = np.full(S, -1, dtype=np.int32)
    iteration[goal_idx] = 0
    actions = np.zeros((S, 4), dtype=bool)
    stays = ns == np.arange(S)[:, None]
    k = 0
    while True:
        k += 1
        cand = kn & (iteration == -1)
        hits = cand[:, None] & ~stays & (iteration[ns] == k - 1)
        reached = hits.any(axis=1)
        if not reached.any():
            break
        actions[reached] = hits[reached]
        iteration[reached] = k
    policy = np.full(S, -1, dtype=np.int8)
    has = actions.any(axis=1)
    if rng is None:
        policy[has] = np.argmax(actions[has], axis=1)
    else:
        for s in np.flatnonzero(has):
            policy[s] = rng.choice(np.flatnonzero(actions[s]))
    return HeuristicPolicy(policy=policy, iteration=iteration, actions=actions, goal_states=goal_idx)


@dataclass(frozen=True)
class WeightedHeuristicPolicy:
    """Result of :func:`heuristic_backpropagation_weighted`.

    Attributes:
        policy: int64[S], π^H(s): the action of a cheapest path to a goal; -1 for goals and unreached states.
        cost: float64[S], cost of that path (0 for goals, inf where no goal is reachable).
        iteration: int64[S], number of actions on that path (0 for goals, -1 unreached).
    """

    policy: np.ndarray
    cost: np.ndarray
    iteration: np.ndarray


def heuristic_backpropagation_weighted(
    next_state: np.ndarray,
    action_cost: np.ndarray,
    goal_states,
    known: np.ndarray | None = None,
    tie_key: np.ndarray | None = None,
) -> WeightedHeuristicPolicy:
    """Heuristic Backpropagation with action costs (Bianchi et al. (2008), Sec. 4.2, as Dijkstra's algorithm).

    Sec. 4.2 calls Heuristic Backpropagation "an application of the basic Dynamic Programming algorithm ...
    defining the policy and the cost of the transitions"; with unit costs it is :func:`heuristic_backpropagation`.
    Here every action has a cost (e.g. 1 for a side and sqrt(2) for a diagonal move on a cell grid), the cost to
    the nearest goal is computed backwards from all goals at once (``scipy.sparse.csgraph.dijkstra``), and
    π^H(s) is an action whose cost plus the successor's cost equals s's cost.

    Args:
        next_state: int[S, A] known successor of each action; ``next_state[s, a] == s`` means blocked/unknown.
        action_cost: float[A] (or float[S, A]) positive costs.
        goal_states: goal state indices (iteration 0).
        known: optional bool[S] of usable states (default all); goals are always usable.
        tie_key: optional float[S]: among equally cheap actions the successor with the smallest key wins, then
            the lowest action index (default: the lowest action index).

    Returns:
        The policy, its cost and the number of actions to a goal of every state.
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    ns = np.asarray(next_state, dtype=np.int64)
    S, A = ns.shape
    cost = np.broadcast_to(np.asarray(action_cost, dtype=np.float64), (S, A))
    if not np.all(cost > 0.0):
        raise ValueError("action costs must be > 0")
    goals = np.unique(np.asarray(goal_states, dtype=np.int64).ravel())
    if goals.size == 0:
        raise ValueError("heuristic backpropagation needs at least one goal state")
    if goals.min() < 0 or goals.max() >= S:
        raise ValueError("goal state index out of range")
    kn = np.ones(S, dtype=bool) if known is None else np.asarray(known, dtype=bool).copy()
    kn[goals] = True
    src = np.repeat(np.arange(S), A)
    dst = ns.ravel()
    ok = (dst != src) & kn[src] & kn[dst]
    # reversed edges (successor -> state): distances from the goals are costs to the goals
    graph = csr_matrix((cost.ravel()[ok], (dst[ok], src[ok])), shape=(S, S))
    dist = dijkstra(graph, directed=True, indices=goals, min_only=True)
    dist[~kn] = np.inf
    total = cost + dist[ns]
    total[(ns == np.arange(S)[:, None]) | ~kn[ns]] = np.inf
    best = total.min(axis=1)
    tie = np.isclose(total, best[:, None], rtol=0.0, atol=1e-9) & np.isfinite(total)
    key = np.zeros(S) if tie_key is None else np.asarray(tie_key, dtype=np.float64)
    ranked = np.where(tie, key[ns], np.inf)
    candidates = tie & (ranked == ranked.min(axis=1, initial=np.inf)[:, None])
    policy = np.where(candidates.any(axis=1), np.argmax(candidates, axis=1), -1).astype(np.int64)
    policy[goals] = -1
    policy[~np.isfinite(dist)] = -1
    iteration = np.full(S, -1, dtype=np.int64)
    iteration[goals] = 0
    for s in np.argsort(dist, kind="stable"):  # successors on a cheapest path come first
        if policy[s] >= 0 and np.isfinite(dist[s]):
            iteration[s] = iteration[ns[s, policy[s]]] + 1
    return WeightedHeuristicPolicy(policy=policy, cost=dist, iteration=iteration)


def heuristic_values(F: np.ndarray, policy: np.ndarray, eta: float = 1.0) -> np.ndarray:
    """The heuristic of Eq. (9) (= Eq. (11) with F = Q̂; Eq. (12) is η = 1), Bianchi et al. (2008).

    ``H(s, a) = max_a' F(s, a') - F(s, a) + η`` if ``a = π^H(s)``, else 0; states with ``π^H(s) = -1`` get 0.
    For F(s,·) = [1.0, 1.1, 1.2, 0.9], π^H(s) = a1 and η = 0.01 this gives H(s, a1) = 0.21 (Fig. 1).

    Args:
        F: float[S, 4] (or [4]) value estimates, Q̂ in HAQL.
        policy: int[S] (or scalar) heuristic policy π^H, -1 = none.
        eta: η, the small margin by which the heuristic action wins.

    Returns:
        float64 H with F's shape.
    """
    F = np.asarray(F, dtype=np.float64)
    single = F.ndim == 1
    F2 = F[None, :] if single else F
    pol = np.atleast_1d(np.asarray(policy, dtype=np.int64))
    H = np.zeros_like(F2)
    rows = np.flatnonzero(pol >= 0)
    a = pol[rows]
    H[rows, a] = F2[rows].max(axis=1) - F2[rows, a] + eta
    return H[0] if single else H


def _combine_sum(F, xi_h):
    return F + xi_h


def _combine_product(F, xi_h):
    return F * xi_h


#: The ⋈ operators of Eq. (8) available by name.
COMBINE: dict[str, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
    "sum": _combine_sum,
    "product": _combine_product,
}


def hal_action_values(F, H, xi: float = 1.0, beta: float = 1.0, combine: str | Callable = "sum") -> np.ndarray:
    """The quantity maximised by the HAL rule, ``F(s,a) ⋈ ξ H(s,a)^β`` (Bianchi et al. (2008), Eq. (8)).

    Args:
        F: value estimates F(s, ·) (Q̂ for HAQL).
        H: heuristic values H(s, ·).
        xi: ξ, weight of the heuristic.
        beta: β, exponent of the heuristic.
        combine: ⋈, ``"sum"``, ``"product"`` or any callable ``(F, ξH^β) -> values``.
    """
    op = COMBINE[combine] if isinstance(combine, str) else combine
    F = np.asarray(F, dtype=np.float64)
    H = np.asarray(H, dtype=np.float64)
    return op(F, xi * np.power(H, beta))


def hal_select_action(
    F,
    H,
    rng: np.random.Generator,
    p: float = 0.9,
    xi: float = 1.0,
    beta: float = 1.0,
    combine: str | Callable = "sum",
    return_exploratory: bool = False,
):
    """The generic HAL action rule, Bianchi et al. (2008), Eq. (8).

    With probability ``1 - p`` (drawn as ``u < 1 - p``, ``u ~ U[0, 1)``) a uniformly random action, otherwise
    the action maximising ``F ⋈ ξ H^β`` (ties broken uniformly). With ⋈ = sum and ξ = β = 1 this is Eq. (10)
    (p = 1 - ε); ``H=None`` means no heuristic (plain ε-greedy on F). This is the numpy-generator version used
    by the robot learner; the grid kernels and :class:`haql_core.agents.TabularAgent` draw the same rule from
    their xorshift64* stream.

    Returns:
        the action, or ``(action, exploratory)`` with ``return_exploratory``.
    """
    F = np.asarray(F, dtype=np.float64)
    if rng.random() < 1.0 - p:
        a, explored = int(rng.integers(F.shape[-1])), True
    else:
        vals = F if H is None else hal_action_values(F, H, xi, beta, combine)
        best = np.flatnonzero(vals == vals.max())
        a, explored = int(best[0] if best.size == 1 else best[rng.integers(best.size)]), False
    return (a, explored) if return_exploratory else a
