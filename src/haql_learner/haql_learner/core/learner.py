"""Tabular Q-learning / HAQL for the robot experiment (Bianchi et al. (2008), Table II, Sec. 6.3).

The learner is environment-agnostic: it sees discrete states, chooses actions with Eq. (10), and updates
Q with the Q-learning rule of Table II. HAQL's heuristic values are Eq. (12) with a margin ``eta`` instead
of the grid experiments' 1 (see :attr:`LearnerConfig.eta`), computed once when the heuristic is installed
and kept afterwards (Sec. 6.2: "the value of the heuristic is maintained").

Implementation notes:
    * Reaching the goal gives r = +1000 for that action (instead of -10) and is terminal: no bootstrap.
      An episode cut by the step cap bootstraps normally (it is not a terminal state).
    * Greedy ties are broken uniformly at random with the learner's own seeded generator.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
from haql_core.agents import q_learning_update  # Eq. (4)
from haql_core.heuristic import hal_select_action  # Eq. (8)/(10)
from haql_core.heuristic import heuristic_values  # Eq. (11)/(12)
from haql_core.params import build_config, check_fields, config_field, params_from_dataclass

__all__ = ["LearnerConfig", "TabularLearner", "heuristic_values", "q_update", "select_action"]


@dataclass(frozen=True)
class LearnerConfig:
    """Learning parameters; defaults are Bianchi et al. (2008), Sec. 6.3 unless noted.

    One :func:`haql_core.params.config_field` per field: the learner node's parameters and haql-robot's flags.
    """

    algorithm: str = config_field("haql", "'q' (Q-learning) or 'haql'")
    episodes: int = config_field(10, "episodes per session (10 in the paper)", 1, 10**9)
    acceleration_episode: int = config_field(
        5,
        "first episode that uses the heuristic (5: 'from the 5th episode "
        "onwards'); the heuristic is built at the end of the episode before it",
        2,
        10**9,
    )
    alpha: float = config_field(0.1, "learning rate alpha of Eq. (4) (0.1)", 0.0, 1.0, lo_open=True)
    gamma: float = config_field(
        0.99,
        "discount factor gamma of Eq. (4) (0.99); 1 is refused: without discounting "
        "Q grows without bound over capped, non-terminal episodes",
        0.0,
        1.0,
        hi_open=True,
    )
    epsilon: float = config_field(0.1, "exploration rate, 1 - p in Eq. (10) (0.1, 'exploration rate of 10%')", 0.0, 1.0)
    eta: float = config_field(
        5.0,
        "heuristic margin eta of Eq. (11)/(12); not given for Sec. 6.3 (the grid "
        "experiments use 1): 5 because one update moves Q by about alpha*|r| = 1 (README: "
        "eta = 1 is used up after one visit, eta >= 20 immobilises the robot against walls)",
        0.0,
        1e6,
    )
    goal_reward: float = config_field(1000.0, "reinforcement for reaching the goal region (+1000)", -1e12, 1e12)
    step_reward: float = config_field(-10.0, "reinforcement for every other action (-10)", -1e12, 1e12)
    max_steps: int = config_field(0, "step cap per episode (not in the paper; 0 = no cap)", 0, 10**12)
    visit_threshold: float = config_field(
        2.0,
        "minimum visits per cell for the map sketch of Structure from "
        "Exploration (Fig 21; the paper does not give its threshold)",
        0.0,
        1e9,
    )
    min_moves: int = config_field(
        1, "minimum observed moves between two sketch cells for the heuristic to cross that border", 0, 10**9
    )
    heuristic_connectivity: int = config_field(
        8,
        "neighbourhood of Heuristic Backpropagation over the cells: 4 (the "
        "paper's side moves) or 8 (plus diagonals where both side cells are "
        "passable, cost sqrt(2))",
    )
    heuristic_tie_break: str = config_field(
        "wall",
        "between equally short routes: 'order' (fixed direction order; "
        "the paper keeps one of the equally good actions) or 'wall' (the "
        "neighbour with the fewest bump records first)",
    )

    def __post_init__(self):
        check_fields(self, learner_parameters())  # types, finiteness, ranges
        if self.algorithm not in ("q", "haql"):
            raise ValueError(f"algorithm must be 'q' or 'haql', got {self.algorithm!r}")
        if self.episodes < 1:
            raise ValueError(f"episodes must be >= 1, got {self.episodes}")
        if self.acceleration_episode < 2:
            raise ValueError(f"acceleration_episode must be >= 2, got {self.acceleration_episode}")
        if not 0.0 < self.alpha <= 1.0:
            raise ValueError(f"alpha must be in (0, 1], got {self.alpha}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {self.gamma}")
        if not 0.0 <= self.epsilon <= 1.0:
            raise ValueError(f"epsilon must be in [0, 1], got {self.epsilon}")
        if self.eta < 0.0:
            raise ValueError(f"eta must be >= 0, got {self.eta}")
        if self.max_steps < 0:
            raise ValueError(f"max_steps must be >= 0, got {self.max_steps}")
        if self.heuristic_connectivity not in (4, 8):
            raise ValueError(f"heuristic_connectivity must be 4 or 8, got {self.heuristic_connectivity}")
        if self.heuristic_tie_break not in ("order", "wall"):
            raise ValueError(f"heuristic_tie_break must be 'order' or 'wall', got {self.heuristic_tie_break!r}")

    @classmethod
    def from_dict(cls, d: dict) -> LearnerConfig:
        """Build from a dict, rejecting unknown keys with a message naming them."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"unknown learner parameter(s): {', '.join(unknown)}")
        return build_config(cls, learner_parameters(), d)


def learner_parameters() -> dict:
    """The :class:`haql_core.params.Param` table of :class:`LearnerConfig`.

    The one table the learner node, ``haql-launch --set`` and ``haql-robot`` check against.
    """
    return params_from_dataclass(LearnerConfig)


def q_update(q: np.ndarray, s: int, a: int, r: float, s_next: int, terminal: bool, alpha: float, gamma: float) -> float:
    """Eq. (4), Table II's update: :func:`haql_core.agents.q_learning_update` (returns the TD error)."""
    return q_learning_update(q, s, a, r, s_next, terminal, alpha, gamma)


def select_action(
    q_row: np.ndarray, h_row: np.ndarray | None, epsilon: float, rng: np.random.Generator
) -> tuple[int, bool]:
    """Eq. (10) with p = 1 - ε: :func:`haql_core.heuristic.hal_select_action`; returns ``(action, exploratory)``."""
    return hal_select_action(q_row, h_row, rng, p=1.0 - epsilon, return_exploratory=True)


class TabularLearner:
    """Q table, optional heuristic table, and the learner's random generator.

    Attributes:
        config: the :class:`LearnerConfig`.
        q: float64[n_states, n_actions].
        h: float64[n_states, n_actions] or None before the heuristic is installed.
        policy: int64[n_states] pi^H, or None.
        rng: the generator used for exploration and ties.
    """

    def __init__(self, config: LearnerConfig, n_states: int, n_actions: int, rng: np.random.Generator):
        """Zero-initialised Q ("Initialize Q(s, a)", Table II)."""
        self.config = config
        self.q = np.zeros((n_states, n_actions))
        self.h: np.ndarray | None = None
        self.policy: np.ndarray | None = None
        self.rng = rng

    def install_heuristic(self, policy: np.ndarray) -> None:
        """Compute H once from the current Q by Eq. (12) with ``config.eta`` and use it from now on."""
        self.policy = np.asarray(policy, dtype=np.int64).copy()
        self.h = heuristic_values(self.q, self.policy, self.config.eta)

    def select(self, s: int) -> tuple[int, bool]:
        """Action for state ``s`` by Eq. (10); ``(action, exploratory)``."""
        return select_action(self.q[s], None if self.h is None else self.h[s], self.config.epsilon, self.rng)

    def update(self, s: int, a: int, r: float, s_next: int, terminal: bool) -> float:
        """Table II update with the configured α, γ; returns the TD error."""
        return q_update(self.q, s, a, r, s_next, terminal, self.config.alpha, self.config.gamma)

    # ------------------------------------------------------------ checkpoints
    def save(self, path: Path, extra: dict | None = None, arrays: dict | None = None) -> None:
        """Write Q (and H, pi^H), the RNG state and ``extra`` (JSON-able) to an ``.npz`` atomically."""
        path = Path(path)
        meta = {"config": asdict(self.config), "rng": self.rng.bit_generator.state, "extra": extra or {}}
        data = {"q": self.q, "meta": np.array(json.dumps(meta))}
        if self.h is not None:
            data["h"] = self.h
            data["policy"] = self.policy
        for k, v in (arrays or {}).items():
            data["x_" + k] = v
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez_compressed(tmp, **data)
        tmp.replace(path)

    @classmethod
    def load(cls, path: Path) -> tuple[TabularLearner, dict, dict]:
        """Read a checkpoint written by :meth:`save`; returns ``(learner, extra, arrays)``."""
        with np.load(Path(path), allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            cfg = LearnerConfig(**meta["config"])
            rng = np.random.Generator(np.random.PCG64())
            rng.bit_generator.state = meta["rng"]
            q = z["q"]
            lr = cls(cfg, q.shape[0], q.shape[1], rng)
            lr.q = q.copy()
            if "h" in z:
                lr.h = z["h"].copy()
                lr.policy = z["policy"].copy()
            arrays = {k[2:]: z[k].copy() for k in z.files if k.startswith("x_")}
        return lr, meta["extra"], arrays
