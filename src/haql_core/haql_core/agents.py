"""Readable per-step learners: the reference semantics of the compiled kernels (:mod:`haql_core.kernels`).

:class:`TabularAgent` is environment-agnostic (select an action, learn from one transition), so the same class
drives a grid world here and the ROS learner node elsewhere. :class:`StepwiseGridRunner` runs it in a
:class:`~haql_core.gridworld.GridWorld` exactly like the kernel does, consuming the same xorshift64* stream in
the same order; identical seeds therefore give identical trajectories (tested in ``tests/core``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .gridworld import GridWorld
from .heuristic import hal_action_values, heuristic_values
from .rng import XorShift64Star, rng_state_from_seed
from .structure import StructureRecord

__all__ = ["ALGORITHMS", "StepwiseGridRunner", "TabularAgent", "Transition", "q_learning_update"]

#: Learner names: Q-learning (Eq. (4)), HAQL (Table II), SARSA (Eq. (5)), HA-SARSA (Eq. (10) on SARSA).
ALGORITHMS = ("q", "haql", "sarsa", "hasarsa")


def q_learning_update(
    q: np.ndarray, s: int, a: int, r: float, s2: int, terminal: bool, alpha: float, gamma: float
) -> float:
    """Q-learning, Eq. (4) (the update of Table II), in place: ``Q(s,a) += α[r + γ max_a' Q(s',a') - Q(s,a)]``.

    ``terminal`` drops the bootstrap term. Returns the temporal-difference error. Same floating-point
    operations as the compiled kernels.
    """
    target = r if terminal else r + gamma * float(q[s2].max())
    td = target - float(q[s, a])
    q[s, a] += alpha * td
    return td


class TabularAgent:
    """Tabular Q-learning / SARSA with the HAL action choice of Eq. (10) (Bianchi et al. (2008)).

    Args:
        n_states: number of states S.
        algo: one of :data:`ALGORITHMS`.
        params: a :class:`haql_core.session.LearnerParams`.
        rng: an :class:`XorShift64Star` (shared stream) or a seed for a new one.
        xi, beta, combine: ξ, β and ⋈ of the generic HAL rule, Eq. (8) (``"sum"``, ``"product"`` or a callable).
            The defaults (sum, ξ = β = 1) give Eq. (10), the rule of HAQL and of the compiled kernels.

    Attributes:
        Q: float64[S, 4] action values. H: float64[S, 4] heuristic. policy: int8[S] π^H (-1 = none).
    """

    def __init__(
        self,
        n_states: int,
        algo: str,
        params,
        rng=0,
        xi: float = 1.0,
        beta: float = 1.0,
        combine="sum",
    ):
        if algo not in ALGORITHMS:
            raise ValueError(f"algo must be one of {ALGORITHMS}, got {algo!r}")
        self.algo = algo
        self.params = params
        self.rng = rng if isinstance(rng, XorShift64Star) else XorShift64Star(rng_state_from_seed(rng))
        self.Q = np.zeros((n_states, 4), dtype=np.float64)
        self.H = np.zeros((n_states, 4), dtype=np.float64)
        self.policy = np.full(n_states, -1, dtype=np.int8)
        self.xi, self.beta, self.combine = float(xi), float(beta), combine
        self._eq10 = combine == "sum" and self.xi == 1.0 and self.beta == 1.0

    @property
    def uses_heuristic(self) -> bool:
        """True for HAQL and HA-SARSA."""
        return self.algo in ("haql", "hasarsa")

    @property
    def on_policy(self) -> bool:
        """True for SARSA and HA-SARSA (Eq. (5))."""
        return self.algo in ("sarsa", "hasarsa")

    def set_heuristic(self, policy: np.ndarray) -> None:
        """Adopt π^H and compute H once from the current Q (Eq. (12) with η = ``params.eta``, Sec. 6.2)."""
        self.policy = np.asarray(policy, dtype=np.int8).copy()
        self.H = heuristic_values(self.Q, self.policy, self.params.eta)

    def select_action(self, s: int) -> int:
        """Choose an action by Eq. (10) (Eq. (8) with non-default ξ, β, ⋈).

        With probability ε (= 1 - p) a uniformly random action, else the argmax of Q(s,·) ⋈ ξ H(s,·)^β with
        ties broken uniformly at random.
        """
        p = self.params
        use_h = self.uses_heuristic
        if use_h and p.heuristic_update == "every_step" and self.policy[s] >= 0:
            # Table II, "update the values of H": Eq. (11) with the current Q, at every selection.
            self.H[s] = heuristic_values(self.Q[s], int(self.policy[s]), p.eta)
        if self.rng.explore(p.epsilon):
            return self.rng.action()
        if use_h and not self._eq10:
            vals = list(hal_action_values(self.Q[s], self.H[s], self.xi, self.beta, self.combine))
        elif use_h:
            vals = [self.Q[s, a] + self.H[s, a] for a in range(4)]
        else:
            vals = [self.Q[s, a] for a in range(4)]
        m = max(vals)
        best = [a for a in range(4) if vals[a] == m]
        if len(best) == 1:
            return best[0]
        return best[self.rng.randint(len(best))]

    def update(self, s: int, a: int, r: float, s2: int, terminal: bool, a2: int | None = None) -> None:
        """Q-learning, Eq. (4) (or SARSA, Eq. (5), with ``a2``); a terminal transition bootstraps nothing."""
        alpha, gamma = self.params.alpha, self.params.gamma
        if self.on_policy and not terminal:
            if a2 is None:
                raise ValueError("SARSA needs the next action a2")
            self.Q[s, a] += alpha * (r + gamma * self.Q[s2, a2] - self.Q[s, a])
        else:
            q_learning_update(self.Q, s, a, r, s2, terminal, alpha, gamma)


@dataclass(frozen=True)
class Transition:
    """One executed step."""

    s: int
    a: int
    r: float
    s2: int
    terminal: bool
    truncated: bool


class StepwiseGridRunner:
    """Runs a :class:`TabularAgent` in a grid world one step at a time (the kernel's reference twin).

    Episodes start in a uniformly random start state, end at a goal (reward ``goal_reward`` on the entering
    step, ``step_reward`` otherwise) or are truncated after ``params.max_steps_per_episode`` steps (0 = never).
    Every move is recorded in ``structure`` (Structure from Exploration, Sec. 4.1).
    """

    def __init__(
        self,
        world: GridWorld,
        agent: TabularAgent,
        structure: StructureRecord | None = None,
    ):
        self.world = world
        self.agent = agent
        self.structure = structure if structure is not None else StructureRecord(world.rows, world.cols)
        self.s: int | None = None
        self.a: int | None = None
        self.steps = 0

    def start_episode(self) -> int:
        """Draw a start state (from the agent's stream) and return it."""
        st = self.world.start_states
        self.s = int(st[self.agent.rng.randint(len(st))])
        self.structure.record_visit(self.s)
        self.steps = 0
        self.a = self.agent.select_action(self.s) if self.agent.on_policy else None
        return self.s

    def step(self) -> Transition:
        """Select (Q-learning) or use (SARSA) the action, move, learn; returns the transition."""
        ag, w, p = self.agent, self.world, self.agent.params
        s = self.s
        a = self.a if ag.on_policy else ag.select_action(s)
        s2 = int(w.next_state[s, a])
        self.structure.record(s, a, s2)
        self.steps += 1
        if w.is_goal[s2]:
            ag.update(s, a, p.goal_reward, s2, True)
            self.s = None
            return Transition(s, a, p.goal_reward, s2, True, False)
        if ag.on_policy:
            a2 = ag.select_action(s2)
            ag.update(s, a, p.step_reward, s2, False, a2)
            self.a = a2
        else:
            ag.update(s, a, p.step_reward, s2, False)
        self.s = s2
        truncated = p.max_steps_per_episode > 0 and self.steps >= p.max_steps_per_episode
        if truncated:
            self.s = None
        return Transition(s, a, p.step_reward, s2, False, truncated)

    def run_episode(self) -> tuple[list[int], bool]:
        """Run one episode; returns the visited states (start included) and whether it was truncated."""
        path = [self.start_episode()]
        while True:
            t = self.step()
            path.append(t.s2)
            if t.terminal or t.truncated:
                return path, t.truncated
