"""Learning sessions in grid worlds: the fast path (compiled kernels) of Q-learning, HAQL, SARSA, HA-SARSA.

A :class:`GridSession` owns Q, H, the "Structure from Exploration" record and its random stream, runs episodes
through :func:`haql_core.kernels.run_episodes_kernel`, lets the world change between episodes
(Sec. 6.2.2-6.2.3) and builds the "Heuristics from Exploration" heuristic (Sec. 4, Eq. (12)) on request.
:func:`run_learning` runs many independent sessions the way ``haql-grid learn`` does.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from .agents import ALGORITHMS
from .gridworld import GridWorld
from .heuristic import HeuristicPolicy, heuristic_backpropagation, heuristic_values
from .params import check_fields, config_field, params_from_dataclass
from .kernels import ALGO_Q, ALGO_SARSA, epsilon_threshold, run_episodes_kernel
from .rng import child_seed, rng_state_from_seed
from .structure import StructureRecord

__all__ = [
    "EpisodeResult",
    "GridSession",
    "LearnerParams",
    "LearningResult",
    "run_learning",
    "session_seeds",
]


@dataclass(frozen=True)
class LearnerParams:
    """Learner configuration; defaults are the paper's values (Bianchi et al. (2008), Sec. 6.1-6.2)."""

    alpha: float = config_field(
        0.1, "alpha, learning rate of Eq. (4) (alpha > 1 overshoots every update's target)", 0.0, 1.0, lo_open=True
    )
    gamma: float = config_field(0.99, "gamma, discount factor of Eq. (4)", 0.0, 1.0, hi_open=True)
    epsilon: float = config_field(0.1, 'epsilon, exploration rate ("10%"); Eq. (10) with p = 1 - epsilon', 0.0, 1.0)
    eta: float = config_field(1.0, "eta, heuristic margin of Eq. (11); Eq. (12) uses eta = 1", 0.0)
    goal_reward: float = config_field(10.0, "reward on the step that enters a goal cell (+10 in Sec. 6)")
    step_reward: float = config_field(-1.0, "reward of every other step (-1 in Sec. 6)")
    max_steps_per_episode: int = config_field(
        0, "truncate an episode after this many steps (0 = no cap); truncations are counted and reported", 0
    )
    heuristic_update: str = config_field(
        "once",
        "'once': H from Eq. (12) computed when acceleration starts and "
        "then kept (Sec. 6.2); 'every_step': Table II's \"update H\", Eq. (11) "
        "recomputed with the current Q at each greedy selection",
        choices=("once", "every_step"),
    )

    def __post_init__(self):
        check_fields(self, params_from_dataclass(LearnerParams))

    def to_dict(self) -> dict:
        """Plain dict (for JSON result files)."""
        return asdict(self)


@dataclass(frozen=True)
class EpisodeResult:
    """Outcome of one episode."""

    steps: int
    truncated: bool


class GridSession:
    """One learning session (one agent, one random stream) in a grid world.

    Args:
        world: the grid world (can be replaced between episodes with :meth:`set_world`).
        algo: ``"q"`` (Eq. (4)), ``"haql"`` (Table II), ``"sarsa"`` (Eq. (5)) or ``"hasarsa"``.
        params: learner parameters.
        seed: int or :class:`numpy.random.SeedSequence`; the session's xorshift64* stream derives from it.

    Attributes:
        Q: float64[S, 4]. H: float64[S, 4] (zero until :meth:`build_heuristic`). policy: int8[S] π^H.
        structure: :class:`StructureRecord`, always recorded. truncated_episodes: number of capped episodes.
        last_truncated: bool[n], which episodes of the last :meth:`run_episodes` call were truncated.
        episodes: episodes run so far. env_steps: environment steps so far.
        heuristic: the last :class:`HeuristicPolicy` built, or None.
    """

    def __init__(self, world: GridWorld, algo: str, params: LearnerParams | None = None, seed=0):
        if algo not in ALGORITHMS:
            raise ValueError(f"algo must be one of {ALGORITHMS}, got {algo!r}")
        self.world = world
        self.algo = algo
        self.params = params if params is not None else LearnerParams()
        self.rng_state = rng_state_from_seed(seed)
        S = world.n_states
        self.Q = np.zeros((S, 4), dtype=np.float64)
        self.H = np.zeros((S, 4), dtype=np.float64)
        self.policy = np.full(S, -1, dtype=np.int8)
        self.structure = StructureRecord(world.rows, world.cols)
        self.truncated_episodes = 0
        self.episodes = 0
        self.env_steps = 0
        self.heuristic: HeuristicPolicy | None = None
        self.last_truncated = np.zeros(0, dtype=bool)
        # visits of each cell at the moment it became a goal (set_world), so that a cell visited while it was
        # still a free cell does not count as a discovered goal (Sec. 6.2.3, goal repositioning)
        self._goal_visit_base = np.zeros(S, dtype=np.int64)

    @property
    def uses_heuristic(self) -> bool:
        """True for HAQL and HA-SARSA."""
        return self.algo in ("haql", "hasarsa")

    def set_world(self, world: GridWorld) -> None:
        """Change walls/goals between episodes (Secs. 6.2.2, 6.2.3); Q, H and the structure are kept."""
        if (world.rows, world.cols) != (self.world.rows, self.world.cols):
            raise ValueError(f"new world is {world.rows}x{world.cols}, session has {self.world.rows}x{self.world.cols}")
        new_goals = world.is_goal & ~self.world.is_goal
        self._goal_visit_base[new_goals] = self.structure.visits[new_goals]
        self.world = world

    def run_episodes(self, n: int) -> np.ndarray:
        """Run ``n`` episodes with the compiled kernel; returns int64[n] steps per episode."""
        n = int(n)
        if n < 0:
            raise ValueError(f"number of episodes must be >= 0, got {n}")
        steps = np.zeros(n, dtype=np.int64)
        trunc = np.zeros(n, dtype=np.bool_)
        if n == 0:
            self.last_truncated = trunc
            return steps
        w, p = self.world, self.params
        if w.start_states.size == 0:
            raise ValueError(f"{w.name}: no start cell can reach a goal; cannot run episodes")
        total = run_episodes_kernel(
            w.next_state,
            w.is_goal,
            w.start_states,
            self.Q,
            self.H,
            self.policy,
            self.rng_state,
            self.structure.visits,
            self.structure.tried,
            self.structure.failed,
            n,
            ALGO_SARSA if self.algo in ("sarsa", "hasarsa") else ALGO_Q,
            self.uses_heuristic,
            self.uses_heuristic and p.heuristic_update == "every_step",
            float(p.alpha),
            float(p.gamma),
            epsilon_threshold(p.epsilon),
            float(p.eta),
            float(p.goal_reward),
            float(p.step_reward),
            int(p.max_steps_per_episode),
            steps,
            trunc,
        )
        self.truncated_episodes += int(trunc.sum())
        self.last_truncated = trunc
        self.episodes += n
        self.env_steps += int(total)
        return steps

    def run_episode(self) -> EpisodeResult:
        """Run one episode from a random free non-goal start cell."""
        before = self.truncated_episodes
        steps = self.run_episodes(1)
        return EpisodeResult(int(steps[0]), self.truncated_episodes > before)

    def discovered_goals(self) -> np.ndarray:
        """Goal states of the current world reached at least once (the *known* final states of Sec. 4.2).

        When the set of final states is not known a priori, the heuristic is built from the known ones and
        rebuilt when a new one is found (Sec. 4.2). A cell that becomes a goal through :meth:`set_world` counts
        only once it is reached *after* the change.
        """
        return np.flatnonzero(self.world.is_goal & (self.structure.visits > self._goal_visit_base))

    def has_undiscovered_goals(self) -> bool:
        """True if the current world has goal cells not reached yet (see :meth:`discovered_goals`)."""
        return len(self.discovered_goals()) < len(self.world.goal_states)

    def rebuild_heuristic_if_new_goal(self) -> bool:
        """Rebuild the heuristic if a goal was reached that the current heuristic does not start from.

        Sec. 4.2: "in the event of the discover of new final state, the heuristic is recomputed" (with
        :meth:`build_heuristic` and its default goals, so H is set again from the current Q by Eq. (12)).
        Returns True if it was rebuilt; does nothing before the first build.
        """
        if self.heuristic is None:
            return False
        found = self.discovered_goals()
        if np.isin(found, self.heuristic.goal_states).all():
            return False
        self.build_heuristic()
        return True

    def build_heuristic(self, goals=None, min_visits: int = 1, min_fraction: float = 0.0) -> HeuristicPolicy:
        """Build the "Heuristics from Exploration" (Secs. 4, 6.2.1): sketch + Heuristic Backpropagation + Eq. (12).

        The map sketch is the structure recorded so far (visited cells, blocked moves, optional visit
        thresholds of Sec. 6.3); π^H is backpropagated from ``goals`` (default: the *known* final states,
        :meth:`discovered_goals`, Sec. 4.2); H is computed now from the current Q with η = ``params.eta`` and
        kept (Sec. 6.2: "calculated only once"). If no goal has been reached yet (default ``goals``), no state
        gets a heuristic (π^H = -1, H = 0) and the learner goes on as plain Q-learning / SARSA.

        Args:
            goals: goal state indices, bool mask [S] or [rows, cols]; default the goal cells of the current
                world that have been visited (reached) so far. Explicit goals are treated as known.
            min_visits: visit-count threshold of the sketch.
            min_fraction: visit-frequency threshold of the sketch.
        """
        if not self.uses_heuristic:
            raise ValueError(f"build_heuristic is only for haql/hasarsa, this session runs {self.algo!r}")
        if goals is None:
            # Sec. 4.2: "the algorithm generates the heuristic using all known final states" -- goals never
            # reached are not known to the learner and must not leak into π^H.
            goal_idx = self.discovered_goals()
            if goal_idx.size == 0:
                S = self.world.n_states
                hp = HeuristicPolicy(
                    policy=np.full(S, -1, dtype=np.int8),
                    iteration=np.full(S, -1, dtype=np.int32),
                    actions=np.zeros((S, 4), dtype=bool),
                    goal_states=goal_idx.astype(np.int64),
                )
                self.policy[:] = -1
                self.H[:] = 0.0
                self.heuristic = hp
                return hp
        else:
            g = np.asarray(goals)
            goal_idx = np.flatnonzero(g.ravel()) if g.dtype == bool else g.astype(np.int64).ravel()
        sketch = self.structure.sketch(min_visits=min_visits, min_fraction=min_fraction, extra_known=goal_idx)
        hp = heuristic_backpropagation(sketch, goal_idx)
        self.policy[:] = hp.policy
        self.H[:] = heuristic_values(self.Q, hp.policy, self.params.eta)
        self.heuristic = hp
        return hp


def session_seeds(seed: int, n: int) -> list[np.random.SeedSequence]:
    """Seeds of ``n`` grid sessions: session i gets :func:`~haql_core.rng.child_seed` ``(seed, i)``.

    (``== SeedSequence(seed).spawn(n)[i]``.)
    """
    return [child_seed(seed, i) for i in range(n)]


@dataclass
class LearningResult:
    """Steps per episode of many sessions (what ``haql-grid learn`` prints)."""

    steps: np.ndarray
    """int64[sessions, episodes]."""
    truncated_episodes: int
    seconds: float

    @property
    def env_steps(self) -> int:
        """Total environment steps."""
        return int(self.steps.sum())

    @property
    def mean_steps(self) -> np.ndarray:
        """Mean over sessions, per episode."""
        return self.steps.mean(axis=0)

    @property
    def std_steps(self) -> np.ndarray:
        """Sample standard deviation (ddof=1) over sessions, per episode (0 for a single session)."""
        if self.steps.shape[0] < 2:
            return np.zeros(self.steps.shape[1])
        return self.steps.std(axis=0, ddof=1)


def run_learning(
    world: GridWorld,
    algo: str,
    params: LearnerParams,
    sessions: int,
    episodes: int,
    accel_episode: int = 10,
    seed: int = 0,
    progress: bool = False,
) -> LearningResult:
    """Run independent sessions; session i is seeded ``SeedSequence(seed).spawn(sessions)[i]``.

    For haql/hasarsa, episodes 1..K-1 (K = ``accel_episode``) explore without heuristic while recording the
    structure, the heuristic is built at the end of episode K-1 (Eq. (12)) from the goals reached so far and
    used from episode K on (Sec. 6.2.1 uses K = 10); it is rebuilt whenever a further goal is reached
    (Sec. 4.2, only matters for maps with several goals). For q/sarsa ``accel_episode`` is ignored.
    """
    if sessions < 1 or episodes < 0:
        raise ValueError(f"need sessions >= 1 and episodes >= 0, got {sessions}, {episodes}")
    if accel_episode < 1:
        raise ValueError(f"accel_episode must be >= 1, got {accel_episode}")
    t0 = time.perf_counter()
    out = np.zeros((sessions, episodes), dtype=np.int64)
    trunc = 0
    seeds = session_seeds(seed, sessions)
    it = range(sessions)
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc=f"{algo} sessions", unit="session", leave=False)
    for i in it:
        sess = GridSession(world, algo, params, seeds[i])
        if sess.uses_heuristic:
            k = min(accel_episode - 1, episodes)
            out[i, :k] = sess.run_episodes(k)
            if k < episodes:
                sess.build_heuristic()
                # Sec. 4.2: while some goals are still unknown, go episode by episode and rebuild the
                # heuristic when a new one is reached (the same random stream, so with every goal known --
                # e.g. the single goal of Sec. 6.2 -- this is exactly one block of episodes).
                while k < episodes and sess.has_undiscovered_goals():
                    out[i, k] = sess.run_episodes(1)[0]
                    k += 1
                    sess.rebuild_heuristic_if_new_goal()
                out[i, k:] = sess.run_episodes(episodes - k)
        else:
            out[i] = sess.run_episodes(episodes)
        trunc += sess.truncated_episodes
    return LearningResult(out, trunc, time.perf_counter() - t0)
