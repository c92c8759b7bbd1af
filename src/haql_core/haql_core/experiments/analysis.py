"""Per-episode statistics of stored sessions into tidy CSV and a raw ``.npz`` (STYLE.md, convention 9).

Files written per experiment directory:

* ``episode_stats.csv`` -- one row per (group, algorithm, episode): sessions, mean, std, 95 % CI of the
  mean, number of truncated sessions. Groups are the configurations plus, for 6.2.1, ``all`` (the 270
  sessions of the nine rooms pooled, as in Fig 11).
* ``ttest.csv`` -- one row per (comparison, episode): Student's t (pooled variance, two-sided) of
  Q-learning minus HAQL steps, p-value, degrees of freedom.
* ``raw_sessions.npz`` -- every session's steps / truncated flags, keys ``<config>__<algorithm>__steps``.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from haql_core import stats

from .protocols import ExperimentSpec

__all__ = ["Comparison", "Group", "analyse", "write_tables"]


@dataclass
class Group:
    """Sessions pooled for one curve: steps/truncated per algorithm."""

    name: str
    label: str
    steps: dict
    truncated: dict


@dataclass
class Comparison:
    """Q-learning vs one HAQL group, per episode."""

    name: str
    label: str
    q: np.ndarray
    haql: np.ndarray
    test: stats.TTestResult


def groups_of(spec: ExperimentSpec, data: dict) -> list[Group]:
    """Curves of an experiment: each configuration, plus the pooled ``all`` for multi-map experiments."""
    out = []
    multi_map = len({c.protocol.world for c in spec.configs}) > 1
    for cfg in spec.configs:
        d = data[cfg.name]
        out.append(
            Group(
                cfg.name,
                cfg.label or cfg.name,
                {a: d[a]["steps"] for a in d},
                {a: d[a]["truncated"] for a in d},
            )
        )
    if multi_map:
        algos = spec.configs[0].algorithms
        out.insert(
            0,
            Group(
                "all",
                f"all {len(spec.configs)} configurations",
                {a: np.concatenate([data[c.name][a]["steps"] for c in spec.configs]) for a in algos},
                {a: np.concatenate([data[c.name][a]["truncated"] for c in spec.configs]) for a in algos},
            ),
        )
    return out


def comparisons_of(spec: ExperimentSpec, groups: list[Group]) -> list[Comparison]:
    """Q-learning vs HAQL for every group that has HAQL; variants are compared with the baseline's Q."""
    by = {g.name: g for g in groups}
    out = []
    for g in groups:
        if "haql" not in g.steps:
            continue
        q = g.steps.get("q")
        if q is None:
            q = by[spec.baseline].steps["q"]
        out.append(Comparison(g.name, g.label, q, g.steps["haql"], stats.student_t_test(q, g.steps["haql"])))
    return out


def analyse(spec: ExperimentSpec, data: dict) -> tuple[list[Group], list[Comparison]]:
    """Groups and comparisons of one experiment's stored sessions (see :func:`~.runner.load_sessions`)."""
    groups = groups_of(spec, data)
    return groups, comparisons_of(spec, groups)


def write_tables(spec: ExperimentSpec, data: dict, directory: Path) -> tuple[list[Group], list[Comparison]]:
    """Write ``episode_stats.csv``, ``ttest.csv`` and ``raw_sessions.npz`` into ``directory``."""
    directory = Path(directory)
    groups, comps = analyse(spec, data)
    with open(directory / "episode_stats.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(
            [
                "experiment",
                "group",
                "algorithm",
                "episode",
                "sessions",
                "mean",
                "std",
                "ci95_low",
                "ci95_high",
                "truncated_sessions",
            ]
        )
        for g in groups:
            for algo, x in g.steps.items():
                d = stats.describe(x, 0.95)
                tr = g.truncated[algo].sum(axis=0)
                for e in range(x.shape[1]):
                    w.writerow(
                        [
                            spec.name,
                            g.name,
                            algo,
                            e + 1,
                            d.n,
                            f"{d.mean[e]:.6g}",
                            f"{d.std[e]:.6g}",
                            f"{d.ci_low[e]:.6g}",
                            f"{d.ci_high[e]:.6g}",
                            int(tr[e]),
                        ]
                    )
    with open(directory / "ttest.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["experiment", "comparison", "episode", "t", "p", "df", "test"])
        for c in comps:
            for e in range(c.test.t.size):
                w.writerow(
                    [
                        spec.name,
                        c.name,
                        e + 1,
                        f"{c.test.t[e]:.6g}",
                        f"{c.test.p[e]:.6g}",
                        c.test.df,
                        "student_pooled_two_sided",
                    ]
                )
    arrays = {}
    for cfg, per_algo in data.items():
        for algo, d in per_algo.items():
            arrays[f"{cfg}__{algo}__steps"] = d["steps"]
            arrays[f"{cfg}__{algo}__truncated"] = d["truncated"]
            if d["heuristic_policy"].size:
                arrays[f"{cfg}__{algo}__heuristic_policy"] = d["heuristic_policy"]
    np.savez_compressed(directory / "raw_sessions.npz", **arrays)
    return groups, comps
