"""The session protocols of Bianchi et al. (2008), Sec. 6.2.1-6.2.3, as data.

A :class:`Protocol` says what one training session does episode by episode: which world is used, when it
changes (Sec. 6.2.2 closes a hallway, Sec. 6.2.3 moves the goal), and after which episode HAQL builds its
heuristic with "Heuristics from Exploration" (Structure from Exploration + Heuristic Backpropagation,
Eq. (12)). Q-learning runs the same protocol and simply never builds a heuristic. :func:`run_session`
executes one session with the core's :class:`~haql_core.session.GridSession`.

Episode numbers are 1-based as in the paper.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field

import numpy as np

from haql_core.gridworld import GridWorld
from haql_core.session import GridSession, LearnerParams

from . import worlds

__all__ = [
    "ALGORITHMS",
    "EXPERIMENTS",
    "Config",
    "ExperimentSpec",
    "Protocol",
    "SessionRecord",
    "experiment_specs",
    "run_session",
]

ALGORITHMS = ("q", "haql")
"""Algorithm identifiers of :class:`~haql_core.session.GridSession`: Q-learning and HAQL."""

DEFAULT_STEP_CAP = 3_000_000
"""Per-episode step cap. Legitimate episodes stay far below it (the longest, episode 5000/5001 of Sec. 6.2.3
after the goal moved, take about 1-2.3 M steps on our maps), while a trapped HAQL session (eta = 1, see the
README) would otherwise circle for billions of steps; each capped episode costs the cap, so the cap is also
the run-time price of a trap."""

EXPERIMENTS = ("6.2.1", "6.2.2", "6.2.3")
"""Experiment names, in the paper's order; the position is the experiment's seed index."""


@dataclass(frozen=True)
class Protocol:
    """One session, episode by episode.

    Attributes:
        episodes: number of episodes.
        world: ASCII map used from episode 1.
        changed_world: ASCII map used from episode ``change_at`` on (None: the world never changes).
        change_at: 1-based episode at whose *start* ``changed_world`` replaces ``world`` (Q, structure and
            H are kept).
        heuristic_after: HAQL builds its heuristic at the *end* of this 1-based episode, from the
            structure seen so far and the goal of the world in use, and uses it from the next episode.
    """

    episodes: int
    world: str
    changed_world: str | None = None
    change_at: int = 0
    heuristic_after: int = 9

    def __post_init__(self):
        if self.episodes < 1:
            raise ValueError(f"episodes must be >= 1, got {self.episodes}")
        if not 1 <= self.heuristic_after < self.episodes:
            raise ValueError(
                f"the heuristic is built after episode {self.heuristic_after}, which needs 1 <= it < episodes "
                f"({self.episodes})"
            )
        if self.changed_world is not None and not 1 < self.change_at <= self.episodes:
            raise ValueError(f"change_at must be in 2..episodes ({self.episodes}), got {self.change_at}")

    def digest(self) -> str:
        """Short hash of everything that determines the session's results."""
        return hashlib.sha256(json.dumps(asdict(self), sort_keys=True).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Config:
    """One configuration of an experiment (a map, or a parameter variant).

    Attributes:
        name: identifier used in file names and CSV (e.g. ``room_3``, ``goal_repositioning_eta10``).
        protocol: the session protocol.
        params: LearnerParams fields for this configuration.
        algorithms: which algorithms run (variants of the heuristic run HAQL only).
        seed_index: index in the seed tree; configurations sharing it run sessions with the same seeds
            (a variant uses its base configuration's index, so its sessions are paired with it).
        label: human-readable name for figures and the report.
    """

    name: str
    protocol: Protocol
    params: dict
    algorithms: tuple[str, ...] = ALGORITHMS
    seed_index: int = 0
    label: str = ""


@dataclass(frozen=True)
class ExperimentSpec:
    """An experiment: configurations x algorithms x sessions.

    Attributes:
        name: ``6.2.1``, ``6.2.2``, ``6.2.3`` (or a test name).
        sessions: sessions per configuration and algorithm.
        configs: the configurations.
        seed_index: index of the experiment in the seed tree.
        baseline: configuration whose Q-learning sessions the variants are compared with (6.2.3).
    """

    name: str
    sessions: int
    configs: tuple[Config, ...]
    seed_index: int = 0
    baseline: str = ""
    info: dict = field(default_factory=dict)


@dataclass
class SessionRecord:
    """Raw result of one session.

    Attributes:
        steps: int64[episodes], actions executed in each episode.
        truncated: bool[episodes], episodes ended by the per-episode step cap before reaching the goal.
        heuristic_policy: int8[S], the HAQL heuristic action of every state right after it was built
            (-1 where no heuristic is defined); empty for Q-learning.
    """

    steps: np.ndarray
    truncated: np.ndarray
    heuristic_policy: np.ndarray


def run_session(protocol: Protocol, algorithm: str, params: dict, seed) -> SessionRecord:
    """Run one training session of ``algorithm`` under ``protocol``.

    Episodes run in blocks through :meth:`GridSession.run_episodes` between the protocol's events (world
    change at the start of ``change_at``, heuristic built at the end of ``heuristic_after``). An episode
    whose length reaches the step cap ``max_steps_per_episode`` is flagged truncated (an episode that
    happens to reach the goal exactly on its cap-th step is counted as truncated too).

    Args:
        protocol: what happens when (Sec. 6.2.1-6.2.3).
        algorithm: ``"q"`` or ``"haql"``.
        params: LearnerParams fields.
        seed: int or numpy SeedSequence for the session's RNG.
    """
    world = GridWorld.from_ascii(protocol.world, name="world")
    changed = GridWorld.from_ascii(protocol.changed_world, name="changed_world") if protocol.changed_world else None
    lp = LearnerParams(**params)
    session = GridSession(world, algorithm, lp, seed)
    n = protocol.episodes
    # Block boundaries (0-based episode index at which something happens before the episode runs).
    events = {n}
    if changed is not None:
        events.add(protocol.change_at - 1)
    if algorithm == "haql":
        events.add(protocol.heuristic_after)
    steps = np.empty(n, dtype=np.int64)
    policy = np.empty(0, dtype=np.int8)
    done = 0
    for stop in sorted(events):
        if algorithm == "haql" and done == protocol.heuristic_after:  # end of episode `heuristic_after`
            session.build_heuristic()
            policy = session.policy.astype(np.int8).copy()
        if changed is not None and done == protocol.change_at - 1:  # start of episode `change_at`
            session.set_world(changed)
        steps[done:stop] = session.run_episodes(stop - done)
        done = stop
    cap = int(lp.max_steps_per_episode)
    truncated = steps >= cap if cap > 0 else np.zeros(n, dtype=bool)
    return SessionRecord(steps=steps, truncated=truncated, heuristic_policy=policy)


def _params(step_cap: int, eta: float, heuristic_update: str) -> dict:
    p = asdict(LearnerParams())
    p.update(max_steps_per_episode=int(step_cap), eta=float(eta), heuristic_update=heuristic_update)
    return p


VARIANTS_6_2_3 = {
    "eta10": {"eta": 10.0, "label": "HAQL, eta = 10"},
    "eta100": {"eta": 100.0, "label": "HAQL, eta = 100"},
    "every_step": {"heuristic_update": "every_step", "label": 'HAQL, H updated every step (Table II "update H")'},
}
"""HAQL variants run next to the paper's setting in Sec. 6.2.3 to find what restores its claim."""


def experiment_specs(
    names,
    *,
    sessions: int = 30,
    episodes: dict | None = None,
    step_cap: int = DEFAULT_STEP_CAP,
    eta: float = 1.0,
    heuristic_update: str = "once",
    acceleration_episode: int = 10,
    move_episode: int = 5000,
    variants=tuple(VARIANTS_6_2_3),
) -> list[ExperimentSpec]:
    """The experiments of Sec. 6.2 with the paper's settings (defaults) or overrides.

    Args:
        names: experiment names out of :data:`EXPERIMENTS`.
        sessions: sessions per configuration and algorithm (paper: 30).
        episodes: episodes per session by experiment name (defaults 1000, 1000, 10000).
        step_cap: per-episode step cap (0 = none); capped episodes are recorded as truncated.
        eta: eta of Eq. (11) (paper: 1, Eq. (12)).
        heuristic_update: ``"once"`` (paper, Sec. 6.2) or ``"every_step"`` (Table II's "update H").
        acceleration_episode: first episode using the heuristic in 6.2.1/6.2.2 (paper: 10); in 6.2.2 the
            right hallway is closed at its start.
        move_episode: 6.2.3: the goal is moved at the start of this episode (paper: 5000, i.e. "at the end
            of the 4999th"); HAQL builds its heuristic at its end.
        variants: 6.2.3 HAQL variants (keys of :data:`VARIANTS_6_2_3`) run in addition to the paper setting.
    """
    eps = {"6.2.1": 1000, "6.2.2": 1000, "6.2.3": 10000}
    eps.update(episodes or {})
    base = _params(step_cap, eta, heuristic_update)
    out = []
    for name in names:
        if name not in EXPERIMENTS:
            raise ValueError(f"unknown experiment {name!r}; choose from {', '.join(EXPERIMENTS)}")
        idx = EXPERIMENTS.index(name)
        if name == "6.2.1":
            configs = tuple(
                Config(
                    name=room,
                    protocol=Protocol(eps[name], worlds.map_text(room), heuristic_after=acceleration_episode - 1),
                    params=base,
                    seed_index=k,
                    label=f"configuration {k + 1}",
                )
                for k, room in enumerate(worlds.ROOM_CONFIGS)
            )
            out.append(ExperimentSpec(name, sessions, configs, idx))
        elif name == "6.2.2":
            proto = Protocol(
                eps[name],
                worlds.map_text(worlds.MODIFIED_ENV_MAPS[0]),
                changed_world=worlds.map_text(worlds.MODIFIED_ENV_MAPS[1]),
                change_at=acceleration_episode,
                heuristic_after=acceleration_episode - 1,
            )
            out.append(ExperimentSpec(name, sessions, (Config("modified_env", proto, base),), idx))
        else:
            proto = Protocol(
                eps[name],
                worlds.map_text("goal_repositioning_before"),
                changed_world=worlds.map_text("goal_repositioning_after"),
                change_at=move_episode,
                heuristic_after=move_episode,
            )
            label = f"HAQL, eta = {eta:g}" + (", H updated every step" if heuristic_update == "every_step" else "")
            configs = [Config("goal_repositioning", proto, base, label=label)]
            for v in variants:
                if v not in VARIANTS_6_2_3:
                    raise ValueError(f"unknown 6.2.3 variant {v!r}; choose from {', '.join(VARIANTS_6_2_3)}")
                over = dict(VARIANTS_6_2_3[v])
                vlabel = over.pop("label")
                p = dict(base, **over)
                if p == base:
                    continue  # the main run already uses this setting
                configs.append(Config(f"goal_repositioning_{v}", proto, p, ("haql",), 0, vlabel))
            out.append(ExperimentSpec(name, sessions, tuple(configs), idx, baseline="goal_repositioning"))
    return out
