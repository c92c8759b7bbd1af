"""Grid-world adapter of :mod:`haql_core.sweep`: ``haql-sweep grid EXPERIMENT --param NAME=V1,V2 ...`` (issue 16).

One trial = one session index at one point: every configuration and algorithm of that experiment
(6.2.1: 9 rooms x {Q-learning, HAQL}) with the seeds of ``haql-grid reproduce``
(:func:`haql_core.experiments.runner.session_seed`), stored under ``<out>/points/<point>/`` in the
``reproduce`` layout (a session already stored with the same key is not run again). A point with
``reproduce``'s settings therefore gives exactly ``reproduce``'s sessions. The report of a point
(``--report eta=10``) is the experiment's section of the ``reproduce`` report, from those files.

Sweepable: the options of ``reproduce`` (eta, heuristic_update, acceleration_episode, move_episode, episodes,
step_cap) and the learning parameters alpha, gamma, epsilon (LearnerParams fields).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from haql_core.session import LearnerParams
from haql_core.sweep import Adapter, SweepError, SweepParam, parse_params, point_id, points

from . import outputs, report, runner
from .protocols import EXPERIMENTS, experiment_specs

__all__ = ["GridSweep", "grid_adapter", "report_point"]

_OPTIONS = ("eta", "heuristic_update", "acceleration_episode", "move_episode", "episodes", "step_cap")
_LEARNING = ("alpha", "gamma", "epsilon")


def _check_learning(name):
    def check(v):
        LearnerParams(**{**asdict(LearnerParams()), name: v})

    return check


def _at_least(low):
    def check(v):
        if v < low:
            raise ValueError(f"must be >= {low}")

    return check


GRID_PARAMS = {
    "eta": SweepParam("eta", float, _check_learning("eta")),
    "heuristic_update": SweepParam("heuristic_update", str, choices=("once", "every_step")),
    "acceleration_episode": SweepParam("acceleration_episode", int, _at_least(2)),
    "move_episode": SweepParam("move_episode", int, _at_least(2)),
    "episodes": SweepParam("episodes", int, _at_least(2)),
    "step_cap": SweepParam("step_cap", int, _at_least(0)),
    **{n: SweepParam(n, float, _check_learning(n)) for n in _LEARNING},
}


@dataclass
class GridSweep(Adapter):
    """Adapter of one experiment of Sec. 6.2 (see the module docstring)."""

    experiment: str = "6.2.1"

    def specs(self, point: dict):
        """The experiment's spec at ``point`` (``reproduce``'s settings with the point's values)."""
        s = dict(self.settings["base"], **{k: v for k, v in point.items() if k in _OPTIONS})
        eps = s.pop("episodes")
        specs = experiment_specs(
            [self.experiment],
            episodes={self.experiment: eps} if eps else None,
            variants=tuple(self.settings["variants"]),
            **s,
        )
        learning = {k: v for k, v in point.items() if k in _LEARNING}
        if learning:
            specs = [
                replace(sp, configs=tuple(replace(c, params={**c.params, **learning}) for c in sp.configs))
                for sp in specs
            ]
        for sp in specs:
            for c in sp.configs:
                LearnerParams(**c.params)
        return specs

    def episodes_that_matter(self, point: dict) -> tuple[int, int]:
        """6.2.1/6.2.2: from the acceleration episode on; 6.2.3: after the goal moved (episode move + 1 on)."""
        proto = self.specs(point)[0].configs[0].protocol
        first = proto.heuristic_after + 1
        return first, proto.episodes

    def trial(self, trial: dict) -> dict:
        """Every configuration and algorithm of one session at one point (stored sessions are reused)."""
        point, k = trial["point"], int(trial["session"])
        root = Path(self.out) / "points" / point_id(point)
        tasks = [t for t in runner.plan_tasks(self.specs(point), self.settings["seed"], root) if t.index == k]
        rows, ran = [], 0
        for t in runner.pending_tasks(tasks):
            runner.execute(t)
            ran += 1
        for t in tasks:
            with np.load(t.path) as z:
                rows.append(
                    {
                        "configuration": t.config.name,
                        "algorithm": t.algorithm,
                        "steps": z["steps"].tolist(),
                        "truncated": z["truncated"].tolist(),
                    }
                )
        return {"rows": rows, "sessions_run": ran}


def grid_adapter(a) -> tuple[GridSweep, dict, dict]:
    """The adapter, the swept parameters and the settings of ``haql-sweep grid`` (parsed ``a``)."""
    if a.experiment not in EXPERIMENTS:
        raise SweepError(f"experiment: a sweep runs one experiment ({', '.join(EXPERIMENTS)}), not {a.experiment!r}")
    if a.sessions < 2:
        raise SweepError("--sessions must be >= 2 (the t-test needs two sessions per algorithm)")
    params = parse_params(a.param, GRID_PARAMS)
    base = {
        "sessions": a.sessions,
        "episodes": a.episodes,
        "step_cap": a.step_cap,
        "eta": a.eta,
        "heuristic_update": a.heuristic_update,
        "acceleration_episode": a.acceleration_episode,
        "move_episode": a.move_episode,
    }
    settings = {
        "kind": "grid",
        "experiment": a.experiment,
        "params": {k: list(v) for k, v in params.items()},
        "seed": a.seed,
        "base": base,
        "variants": list(a.variants),
    }
    adapter = GridSweep(
        kind=f"grid {a.experiment}", out=str(Path(a.out).resolve()), settings=settings, experiment=a.experiment
    )
    errors = []
    for pt in points(params):  # a combination that fails is a failed trial; no valid point at all is a usage error
        try:
            adapter.specs(pt)
            break
        except ValueError as exc:
            errors.append(f"{point_id(pt)}: {exc}")
    else:
        raise SweepError(f"no valid point in the sweep ({'; '.join(errors[:3])})")
    return adapter, params, settings


def report_point(adapter: GridSweep, point: dict) -> Path:
    """The experiment's ``reproduce`` report section for one point, from its stored sessions."""
    root = Path(adapter.out) / "points" / point_id(point)
    spec = adapter.specs(point)[0]
    d = root / spec.name
    d.mkdir(parents=True, exist_ok=True)
    data = runner.load_sessions(spec, root)
    measured = outputs.make_outputs(spec, data, d)
    step_cap = int(point.get("step_cap", adapter.settings["base"]["step_cap"]))
    section = {
        "6.2.1": report.section_unknown_env,
        "6.2.2": report.section_modified_env,
        "6.2.3": report.section_goal_repositioning,
    }[spec.name](measured, step_cap)
    head = f"# Sweep point {point_id(point)} of `haql-sweep grid {spec.name}`\n\n"
    (d / "report.md").write_text(head + section.replace("](" + spec.name + "/", "]("))
    return d / "report.md"


__all__ += ["GRID_PARAMS", "parse_params"]
