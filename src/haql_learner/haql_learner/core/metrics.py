"""Pure metrics of robot runs (Bianchi et al. (2008), Sec. 6.3, Table III, Figs 21-24); no ROS, no file I/O.

Both data sources -- result directories of the in-process driver and MCAP bags of the node graph -- are
turned into a :class:`RunData`; everything here works on that.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from haql_core.robot import CELL_SIZE
from haql_core.stats import T_TEST_NAME, describe, student_t_test

__all__ = [
    "PAPER",
    "OptimumRow",
    "RunData",
    "TableRow",
    "episode_lengths_from_steps",
    "optimum_rows",
    "steps_matrix",
    "table_iii",
]

PAPER = {
    "table_iii": {  # episode: (Q mean, Q std, HAQL mean, HAQL std, |T|, confidence level)
        5: (7902, 8685, 65, 51, 4.942, "0.01%"),
        6: (10108, 10398, 55, 43, 5.295, "0.01%"),
        7: (8184, 12190, 72, 61, 3.644, "0.02%"),
        8: (8941, 8367, 75, 71, 5.803, "0.01%"),
        9: (8747, 9484, 63, 55, 5.015, "0.01%"),
    },
    "example_path": {"q": 12081, "haql": 86},
    "sessions": 30,
}
"""The paper's Sec. 6.3 numbers (Table III, Fig 24 text)."""


@dataclass
class RunData:
    """Everything the analysis needs from one run (results directory or bag).

    Attributes:
        episodes: per-episode rows (dicts with at least algorithm, session, episode, steps, reached_goal,
            truncated, heuristic_active, ground_truth_in_goal).
        visits: {(algorithm, session): int[cells_y, cells_x]} Structure from Exploration visit counts.
        heuristics: {(algorithm, session): (direction, iteration, sketch)} arrays [cells_y, cells_x].
        paths: {(algorithm, session, episode): float[n, 6]} estimate (x, y, theta) + truth (x, y, theta).
        source: where the data came from.
        walls: optional (occupied bool[rows, cols] with row 0 at the lowest y, resolution m, (origin_x, origin_y))
            of the arena, drawn under the figures.
        optimal_paths: {(session, episode): float[n, 3]} noise-free optimal paths (x, y, theta) from the
            episodes' start poses (:mod:`haql_learner.core.optimum`), drawn in Fig 24.
        settings: run settings the optimum needs: ``map`` (map_server yaml, "" = default arena), the simulator's
            ``translation_stop``, the learner's ``epsilon``, the ``goal`` region (x_min, x_max, y_min, y_max);
            absent keys mean the defaults.
        grid: (cell size m, origin x, origin y) of the cell arrays (visits, heuristics): the state grid the run
            used (from its Heuristic / visit-map messages; the paper's 0.5 m cells from (0, 0) otherwise).
        notes: one-line remarks on the input for the report (missing topics, unreadable bags left out).
    """

    episodes: list[dict] = field(default_factory=list)
    visits: dict = field(default_factory=dict)
    heuristics: dict = field(default_factory=dict)
    paths: dict = field(default_factory=dict)
    source: str = ""
    walls: tuple | None = None
    optimal_paths: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    grid: tuple = (CELL_SIZE, 0.0, 0.0)

    def algorithms(self) -> list[str]:
        """Algorithms present, Q-learning first."""
        algs = {e["algorithm"] for e in self.episodes}
        return [a for a in ("q", "haql") if a in algs] + sorted(algs - {"q", "haql"})


def steps_matrix(episodes: list[dict], algorithm: str) -> tuple[list[int], np.ndarray]:
    """Steps per episode as an array (sessions, episodes) for one algorithm.

    Only sessions with the largest common number of episodes are kept (a session cut short by an
    interrupted run would otherwise make the array ragged).

    Returns:
        ``(session_ids, steps)``; ``steps`` is float64 (sessions, episodes), empty (0, 0) if none.
    """
    by_session: dict[int, dict[int, int]] = {}
    for e in episodes:
        if e["algorithm"] == algorithm:
            by_session.setdefault(int(e["session"]), {})[int(e["episode"])] = int(e["steps"])
    if not by_session:
        return [], np.zeros((0, 0))
    counts = {k: len(v) for k, v in by_session.items()}
    n = max(counts.values())
    ids = sorted(k for k, c in counts.items() if c == n and set(by_session[k]) == set(range(1, n + 1)))
    return ids, np.array([[by_session[k][i] for i in range(1, n + 1)] for k in ids], dtype=np.float64)


def episode_lengths_from_steps(steps: list[tuple[str, int, int, int]]) -> list[dict]:
    """Episode rows from per-step records ``(algorithm, session, episode, step)`` (last step = length).

    Used when a bag holds ``LearningStep`` messages but lost the ``EpisodeSummary`` of an episode.
    """
    last: dict[tuple[str, int, int], int] = {}
    for alg, ses, ep, st in steps:
        key = (alg, int(ses), int(ep))
        last[key] = max(last.get(key, 0), int(st))
    return [{"algorithm": a, "session": s, "episode": e, "steps": n} for (a, s, e), n in sorted(last.items())]


@dataclass(frozen=True)
class TableRow:
    """One row of Table III."""

    episode: int
    q_mean: float
    q_std: float
    haql_mean: float
    haql_std: float
    abs_t: float
    p_value: float
    n_q: int
    n_haql: int


def table_iii(q_steps: np.ndarray, haql_steps: np.ndarray, episodes=(5, 6, 7, 8, 9)) -> list[TableRow]:
    """Table III: mean ± std (ddof=1) of steps to the goal and Student's t-test per episode.

    Args:
        q_steps: (sessions, episodes) Q-learning steps.
        haql_steps: (sessions, episodes) HAQL steps.
        episodes: 1-based episodes to tabulate (the paper: 5-9).

    The test is ``haql_core.stats.student_t_test`` (two-sample, pooled variance, two-sided); the paper's
    "confidence level" column is the p-value in percent.
    """
    n_ep = min(q_steps.shape[1], haql_steps.shape[1])
    eps = [e for e in episodes if 1 <= e <= n_ep]
    if not eps:
        return []
    cols = [e - 1 for e in eps]
    qa, ha = q_steps[:, cols], haql_steps[:, cols]
    dq, dh = describe(qa), describe(ha)
    tt = student_t_test(qa, ha) if qa.shape[0] + ha.shape[0] >= 3 else None
    rows = []
    for i, e in enumerate(eps):
        t = float(abs(tt.t[i])) if tt is not None else float("nan")
        p = float(tt.p[i]) if tt is not None else float("nan")
        rows.append(
            TableRow(
                e,
                float(dq.mean[i]),
                float(dq.std[i]),
                float(dh.mean[i]),
                float(dh.std[i]),
                t,
                p,
                qa.shape[0],
                ha.shape[0],
            )
        )
    return rows


TEST_NAME = T_TEST_NAME
"""Name of the t-test used by :func:`table_iii`, for captions."""


@dataclass(frozen=True)
class OptimumRow:
    """HAQL against the optimum in one episode (or pooled over several: ``episode = 0``).

    Attributes:
        episode: 1-based episode, 0 for the pooled row.
        n: HAQL episodes with a known optimum.
        v_star: mean V*, fewest noise-free actions from the episodes' start poses.
        t_star: mean T*, expected actions of the optimal policy run epsilon-greedily.
        haql_mean: mean HAQL steps of those episodes.
        ratio: ``haql_mean / t_star``.
        median_ratio: median over the episodes of ``steps / T*`` of each.
        haql_max: the longest of those HAQL episodes.
        over_300: HAQL episodes longer than 300 steps.
    """

    episode: int
    n: int
    v_star: float
    t_star: float
    haql_mean: float
    ratio: float
    median_ratio: float
    haql_max: int
    over_300: int


def optimum_rows(episodes: list[dict], algorithm: str = "haql", which=(5, 6, 7, 8, 9)) -> list[OptimumRow]:
    """Per-episode rows and a pooled row (``episode = 0``) of ``algorithm`` against V* and T*.

    Uses the rows' ``optimal_steps`` and ``epsilon_greedy_steps`` (finite ones only); episodes without them are
    left out.
    """

    def row(ep: int, rs: list[dict]) -> OptimumRow | None:
        rs = [
            r
            for r in rs
            if np.isfinite(r.get("optimal_steps", np.nan)) and np.isfinite(r.get("epsilon_greedy_steps", np.nan))
        ]
        if not rs:
            return None
        steps = np.array([float(r["steps"]) for r in rs])
        v = np.array([float(r["optimal_steps"]) for r in rs])
        t = np.array([float(r["epsilon_greedy_steps"]) for r in rs])
        return OptimumRow(
            ep,
            len(rs),
            float(v.mean()),
            float(t.mean()),
            float(steps.mean()),
            float(steps.mean() / t.mean()),
            float(np.median(steps / t)),
            int(steps.max()),
            int((steps > 300).sum()),
        )

    mine = [e for e in episodes if e["algorithm"] == algorithm]
    out = [r for ep in which if (r := row(ep, [e for e in mine if int(e["episode"]) == ep])) is not None]
    pooled = row(0, [e for e in mine if int(e["episode"]) in which])
    return out + ([pooled] if pooled is not None else [])
