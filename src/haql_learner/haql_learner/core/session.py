"""One learning session of the robot experiment: episodes of Q-learning or HAQL (Bianchi et al. (2008), Sec. 6.3).

The loop is the lockstep protocol of the node graph (ARCHITECTURE.md), written once and driven either
in-process (:mod:`haql_learner.cli.driver`) or by the learner node, which plugs a ROS-backed environment in:

    reset -> estimate -> state s
    repeat: a = Eq. (10)(s); observation = env.step(a); s' = state(estimate);
            r = +1000 if the estimate is in the goal region else -10; Q update (Table II);
            Structure from Exploration records the estimate; stop at the goal or the step cap.
    HAQL: at the end of episode ``acceleration_episode - 1`` build pi^H (sketch + Heuristic Backpropagation)
    and install H by Eq. (12) with eta.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from haql_core.rng import child_seed
from haql_core.robot import MacroAction

from .environment import Observation, RobotEnvironment
from .heuristic import NO_ACTION, RobotHeuristic, build_robot_heuristic
from .learner import LearnerConfig, TabularLearner
from .state import GoalRegion, StateSpace
from .structure import StructureFromExploration

__all__ = ["EpisodeRecord", "SessionResult", "StepRecord", "robot_session_seeds", "run_session"]


@dataclass(frozen=True)
class StepRecord:
    """One learning step (the fields of ``haql_msgs/LearningStep``)."""

    algorithm: str
    session: int
    episode: int
    step: int
    state: int
    action: int
    next_state: int
    reward: float
    heuristic_active: bool
    heuristic_action: bool
    exploratory: bool
    bumped: bool
    estimate: tuple[float, float, float]
    ground_truth: tuple[float, float, float]
    stamp_ns: int


@dataclass(frozen=True)
class EpisodeRecord:
    """End of an episode (the fields of ``haql_msgs/EpisodeSummary``)."""

    algorithm: str
    session: int
    episode: int
    steps: int
    total_reward: float
    reached_goal: bool
    truncated: bool
    heuristic_active: bool
    ground_truth_in_goal: bool
    wall_seconds: float
    start_truth: tuple[float, float, float] = (math.nan, math.nan, math.nan)


@dataclass
class SessionResult:
    """Everything a session produces.

    Attributes:
        episodes: one :class:`EpisodeRecord` per episode.
        visits: int64[cells_y, cells_x] visit counts of Structure from Exploration.
        heuristic: the :class:`RobotHeuristic` built for HAQL (None for Q-learning).
        paths: {episode: float64[steps + 1, 6]} rows ``(est_x, est_y, est_theta, true_x, true_y, true_theta)``
            for the episodes listed in ``record_paths``.
        learner: the final learner (Q table, H).
    """

    episodes: list[EpisodeRecord] = field(default_factory=list)
    visits: np.ndarray | None = None
    heuristic: RobotHeuristic | None = None
    paths: dict[int, np.ndarray] = field(default_factory=dict)
    learner: TabularLearner | None = None

    @property
    def steps(self) -> np.ndarray:
        """int64[episodes]: steps per episode."""
        return np.array([e.steps for e in self.episodes], dtype=np.int64)


def heuristic_of(structure: StructureFromExploration, goal: GoalRegion, config: LearnerConfig) -> RobotHeuristic:
    """pi^H of the session's records with the heuristic settings of ``config`` (in-process builder)."""
    return build_robot_heuristic(
        structure,
        goal,
        config.visit_threshold,
        config.min_moves,
        config.heuristic_connectivity,
        config.heuristic_tie_break,
    )


def _pose_row(o: Observation) -> list[float]:
    return [*o.estimate, *o.truth]


def run_session(
    env: RobotEnvironment,
    config: LearnerConfig,
    rng: np.random.Generator,
    *,
    session: int = 0,
    space: StateSpace | None = None,
    goal: GoalRegion | None = None,
    record_paths: tuple[int, ...] = (5,),
    on_step: Callable[[StepRecord], None] | None = None,
    on_episode: Callable[[EpisodeRecord], None] | None = None,
    on_heuristic: Callable[[RobotHeuristic], None] | None = None,
    heuristic_provider: Callable[[StructureFromExploration], RobotHeuristic] | None = None,
    checkpoint: Path | None = None,
    resume: bool = False,
    on_learner: Callable[[TabularLearner], None] | None = None,
) -> SessionResult:
    """Run ``config.episodes`` episodes of Q-learning or HAQL against ``env``.

    Args:
        env: the robot (reset/step); its estimates drive learning, its true poses are only recorded.
        config: learning parameters (algorithm, alpha, gamma, epsilon, eta, rewards, step cap, ...).
        rng: the learner's generator (exploration and ties).
        session: session index (for the records).
        space: state discretization (paper defaults when None).
        goal: goal region (paper's when None).
        record_paths: episodes (1-based) whose estimate/true path is kept (Fig 24).
        on_step: called after every step (e.g. to publish ``LearningStep``).
        on_episode: called after every episode.
        on_heuristic: called when the HAQL heuristic is built.
        heuristic_provider: builds pi^H from the session's structure records (default
            :func:`build_robot_heuristic` in-process; the learner node asks the heuristic node instead).
        checkpoint: if given, the learner state (and the environment's, if it has ``get_state``) is saved there
            after every episode.
        resume: continue from ``checkpoint`` if it exists (episodes already done are kept). ``config`` applies to
            the remaining episodes; resumed right after the heuristic was built, pi^H is rebuilt with it, so a
            session can branch there into variants of the heuristic (scripts/robot_ablation.py).
        on_learner: called once with the session's :class:`TabularLearner` before the first episode (read-only
            access to Q, e.g. for the learner node's ``greedy_policy`` topic).
    """
    space = space or StateSpace()
    goal = goal or GoalRegion()
    n_actions = len(MacroAction)
    structure = StructureFromExploration(space)
    result = SessionResult()
    learner = TabularLearner(config, space.n_states, n_actions, rng)
    first_episode = 1
    if resume and checkpoint is not None and Path(checkpoint).exists():
        learner, extra, arrays = TabularLearner.load(checkpoint)
        if learner.config.algorithm != config.algorithm:
            raise ValueError(
                f"checkpoint {checkpoint} is for algorithm {learner.config.algorithm!r}, not {config.algorithm!r}"
            )
        learner.config = config  # the settings given now apply to the remaining episodes
        if "env_state" in extra and hasattr(env, "set_state"):
            env.set_state(extra["env_state"])
        structure.visits = arrays["visits"]
        structure.moves = arrays["moves"]
        structure.failures = arrays["failures"]
        result.episodes = [
            EpisodeRecord(**{**e, "start_truth": tuple(e.get("start_truth", (math.nan,) * 3))})
            for e in extra["episodes"]
        ]
        first_episode = len(result.episodes) + 1
        if config.algorithm == "haql" and first_episode == config.acceleration_episode:
            # resumed right after the heuristic was built: build and install it with the settings given now
            # (the same as the checkpoint's with unchanged settings: H comes from the checkpoint's Q)
            result.heuristic = heuristic_of(structure, goal, config)
            learner.install_heuristic(result.heuristic.policy)
        elif learner.policy is not None:
            result.heuristic = heuristic_of(structure, goal, config)
    result.learner = learner
    if on_learner is not None:
        on_learner(learner)
    alg = config.algorithm
    for episode in range(first_episode, config.episodes + 1):
        t0 = time.perf_counter()
        active = learner.h is not None
        obs = env.reset()
        start = tuple(float(v) for v in obs.truth)
        structure.start_episode(obs.estimate[0], obs.estimate[1])
        s = space.state(*obs.estimate)
        keep = episode in record_paths
        path = [_pose_row(obs)] if keep else None
        total = 0.0
        steps = 0
        reached = False
        while True:
            a, exploratory = learner.select(s)
            before = obs
            obs = env.step(a)
            steps += 1
            s2 = space.state(*obs.estimate)
            reached = goal.contains(obs.estimate[0], obs.estimate[1])
            r = config.goal_reward if reached else config.step_reward
            learner.update(s, a, r, s2, terminal=reached)
            total += r
            structure.observe(
                obs.estimate[0], obs.estimate[1], before.estimate[2], MacroAction(a).translation, obs.bumped
            )
            if keep:
                path.append(_pose_row(obs))
            if on_step is not None:
                pi_h = learner.policy[s] if learner.policy is not None else NO_ACTION
                on_step(
                    StepRecord(
                        alg,
                        session,
                        episode,
                        steps,
                        int(s),
                        int(a),
                        int(s2),
                        float(r),
                        active,
                        bool(active and pi_h == a),
                        exploratory,
                        bool(obs.bumped),
                        tuple(obs.estimate),
                        tuple(obs.truth),
                        int(obs.stamp_ns),
                    )
                )
            s = s2
            if reached or (config.max_steps and steps >= config.max_steps):
                break
        rec = EpisodeRecord(
            alg,
            session,
            episode,
            steps,
            total,
            reached,
            not reached,
            active,
            goal.contains(obs.truth[0], obs.truth[1]),
            time.perf_counter() - t0,
            start,
        )
        result.episodes.append(rec)
        if keep:
            result.paths[episode] = np.asarray(path, dtype=np.float64)
        if alg == "haql" and episode == config.acceleration_episode - 1:
            if heuristic_provider is not None:
                result.heuristic = heuristic_provider(structure)
            else:
                result.heuristic = heuristic_of(structure, goal, config)
            learner.install_heuristic(result.heuristic.policy)
            if on_heuristic is not None:
                on_heuristic(result.heuristic)
        if checkpoint is not None:
            extra = {"episodes": [r.__dict__ for r in result.episodes]}
            if hasattr(env, "get_state"):
                extra["env_state"] = env.get_state()
            learner.save(
                checkpoint,
                extra=extra,
                arrays={"visits": structure.visits, "moves": structure.moves, "failures": structure.failures},
            )
        if on_episode is not None:  # after the checkpoint: a reported episode is never run again on resume
            on_episode(rec)
    result.visits = structure.visits.copy()
    return result


def robot_session_seeds(seed: int, session: int) -> tuple[np.random.SeedSequence, int, int]:
    """(learner seed sequence, simulator seed, MCL seed) of robot session ``session``.

    The three are spawned from :func:`haql_core.rng.child_seed` ``(seed, session)``, the seed every runner
    gives session ``session``.
    """
    learner, sim, mcl = child_seed(seed, session).spawn(3)
    return learner, int(sim.generate_state(1)[0] & 0x7FFFFFFF), int(mcl.generate_state(1)[0] & 0x7FFFFFFF)
