"""Parameter sweeps on Ray Tune: a grid of parameter values x sessions, resumable, one tidy table (issue 16).

``haql-sweep grid ...`` and ``haql-sweep robot ...`` (the command lives in ``haql_learner.cli.sweep``) describe
an experiment by an *adapter* (the grid experiments of Sec. 6.2: :mod:`haql_core.experiments.sweep_grid`; the
robot experiment of Sec. 6.3: ``haql_learner.cli.sweep``) and hand it to :func:`run_sweep`:

* **Trials.** One Ray Tune trial per (point of the parameter grid, session index): ``tune.grid_search`` over
  the list of trials, each trial a Tune function trainable that runs every algorithm (and configuration) of
  that session at that point with the seeds of ``reproduce`` -- so a point with the default settings gives
  exactly the sessions of ``haql-grid reproduce`` / ``haql-robot reproduce`` -- writes their result files under
  ``<out>/points/<point>/`` in the ``reproduce`` layout and reports the steps of every episode as its result.
* **Resume.** The experiment state is Tune's (``<out>/tune/``): rerunning the same command restores it
  (``Tuner.restore``), finished trials are not run again, an interrupted one reruns and skips the sessions it
  had already stored. ``<out>/sweep.json`` holds the settings; other settings into the same ``--out`` are
  refused naming what differs, as ``reproduce`` does.
* **Failures.** A trial that raises (an invalid parameter combination) or whose worker dies (retried once)
  is a row with ``status = error`` and the error in the table, and is named on stderr; it is never dropped.
  ``--retry-failed`` runs the failed trials again.
* **Outputs.** ``<out>/sweep.csv`` (and ``sweep.parquet``): one row per point x session x configuration x
  algorithm x episode, plus one row per failed trial; ``<out>/summary.csv``: per point and algorithm the mean
  steps over the episodes that matter (the adapter says which: robot episodes 5-9 of Table III, grid
  episodes from the acceleration / goal move on) with a 95 % t confidence interval over sessions
  (:func:`haql_core.stats.describe`); ``<out>/fig_<param>.png`` per swept parameter.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "Adapter",
    "SweepError",
    "SweepParam",
    "check_settings",
    "parse_params",
    "point_id",
    "points",
    "run_sweep",
    "summarize",
    "write_figures",
    "write_table",
]


class SweepError(Exception):
    """A user mistake in the sweep's settings; one line, exit code 2."""


@dataclass(frozen=True)
class SweepParam:
    """A parameter that can be swept: its type and how one value is checked.

    Attributes:
        name: the name used in ``--param NAME=V1,V2`` (the field name of the experiment's config).
        kind: ``int``, ``float`` or ``str``.
        check: raises ``ValueError`` (one line) for a value invalid on its own; None = no check.
        choices: allowed values (``str`` parameters or a fixed set of numbers).
        heuristic_only: the value does not change anything before the heuristic is built (robot sweeps
            branch such points from shared episode-4 checkpoints).
    """

    name: str
    kind: type
    check: Callable[[Any], None] | None = None
    choices: tuple = ()
    heuristic_only: bool = False
    help: str = ""


@dataclass
class Adapter:
    """What :func:`run_sweep` needs from an experiment (subclassed by the grid and robot adapters)."""

    kind: str = ""
    out: str = ""
    settings: dict = field(default_factory=dict)

    def trial(self, trial: dict) -> dict:
        """Run one trial ``{"point": {name: value}, "session": k}``; return ``{"rows": [...], ...}``."""
        raise NotImplementedError

    def episodes_that_matter(self, point: dict) -> tuple[int, int]:
        """(first, last) 1-based episodes averaged in the summary and the figures for this point."""
        raise NotImplementedError

    def prepare(self, trials: list[dict], backend_info) -> None:
        """Work shared by several trials, before Tune starts (robot: episode-4 checkpoints). Default: none."""


def _convert(p: SweepParam, text: str):
    text = text.strip()
    if p.kind is int:
        try:
            v = float(text)
        except ValueError:
            raise SweepError(f"--param {p.name}: {text!r} is not an integer") from None
        if not v.is_integer():
            raise SweepError(f"--param {p.name}: {text!r} is not an integer")
        v = int(v)
    elif p.kind is float:
        try:
            v = float(text)
        except ValueError:
            raise SweepError(f"--param {p.name}: {text!r} is not a number") from None
        if not math.isfinite(v):
            raise SweepError(f"--param {p.name}: {text!r} is not a finite number")
    else:
        v = text
    if p.choices and v not in p.choices:
        raise SweepError(f"--param {p.name}: {text!r} is not one of {', '.join(map(str, p.choices))}")
    if p.check is not None:
        try:
            p.check(v)
        except ValueError as exc:
            raise SweepError(f"--param {p.name}={text}: {' '.join(str(exc).split())}") from None
    return v


def parse_params(specs: list[str], table: dict[str, SweepParam]) -> dict[str, tuple]:
    """``["eta=1,2,5", "alpha=0.1,0.2"]`` -> ``{"eta": (1.0, 2.0, 5.0), "alpha": (0.1, 0.2)}``, checked.

    Raises:
        SweepError: no parameter, a malformed item, an unknown name, a repeated name or value, a bad value.
    """
    if not specs:
        raise SweepError(f"give at least one --param NAME=V1,V2,... (names: {', '.join(table)})")
    out: dict[str, tuple] = {}
    for spec in specs:
        name, sep, values = spec.partition("=")
        name = name.strip().replace("-", "_")
        if not sep or not name or not values.strip():
            raise SweepError(f"--param {spec!r}: expected NAME=V1,V2,... (e.g. eta=1,2,5)")
        if name not in table:
            raise SweepError(f"--param {name}: unknown parameter; choose from {', '.join(table)}")
        if name in out:
            raise SweepError(f"--param {name}: given twice")
        vals = tuple(_convert(table[name], v) for v in values.split(",") if v.strip())
        if len(set(vals)) != len(vals):
            raise SweepError(f"--param {name}: a value is repeated ({values})")
        out[name] = vals
    return out


def points(params: dict[str, tuple]) -> list[dict]:
    """The parameter grid: every combination, the first parameter varying slowest."""
    names = list(params)
    return [dict(zip(names, combo)) for combo in itertools.product(*(params[n] for n in names))]


def _fmt(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def point_id(point: dict) -> str:
    """Directory name of a point: ``eta=5`` or ``eta=5,alpha=0.2``."""
    return ",".join(f"{k}={_fmt(v)}" for k, v in point.items())


def check_settings(out: Path, settings: dict) -> None:
    """Refuse an ``--out`` whose ``sweep.json`` was made with other settings; write it when new.

    Raises:
        SweepError: naming every setting that differs.
    """
    path = Path(out) / "sweep.json"
    if path.exists():
        try:
            old = json.loads(path.read_text())
        except ValueError:
            raise SweepError(f"{path}: unreadable; delete it (or the whole --out) or use another --out") from None
        a, b = _flat(old.get("settings", {})), _flat(settings)
        diff = [k for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
        if diff:
            shown = ", ".join(f"{k} (stored {a.get(k)!r}, now {b.get(k)!r})" for k in diff)
            raise SweepError(f"{path}: existing sweep was made with other settings: {shown}; use another --out")
        return
    Path(out).mkdir(parents=True, exist_ok=True)
    tmp = path.with_name("sweep.json.tmp")
    tmp.write_text(json.dumps({"settings": settings}, indent=1))
    tmp.replace(path)


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


# --------------------------------------------------------------------------------------------- Tune
def _trainable(config: dict, adapter: Adapter) -> None:
    """The Tune function trainable: one trial, its rows reported as one result."""
    from ray import tune

    t0 = time.perf_counter()
    res = adapter.trial(config["trial"])
    tune.report(
        {
            "rows_json": json.dumps(res["rows"]),
            "wall_seconds": time.perf_counter() - t0,
            "sessions_run": int(res.get("sessions_run", 0)),
            "done": True,
        }
    )


def run_sweep(
    adapter: Adapter,
    trials: list[dict],
    *,
    retry_failed: bool = False,
    progress: bool = True,
    address: str | None = None,
    workers: int = 0,
) -> tuple[list[dict], dict]:
    """Run (or resume) the trials on Ray Tune; returns (results, timing).

    ``results``: one dict per trial, ``{"trial", "status": "ok"|"error"|"unfinished", "rows", "error",
    "wall_seconds"}``, in the order of ``trials``. Raises ``KeyboardInterrupt`` when interrupted (the state
    is saved; the same command resumes).
    """
    from tqdm import tqdm

    from haql_core.backend import _one_line, ray_session

    import ray
    from ray import tune

    out = Path(adapter.out).resolve()
    exp = out / "tune"
    t0 = time.perf_counter()
    timing: dict = {}
    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")
    with ray_session(address, workers or os.cpu_count() or 1) as info:
        timing.update(
            ray_address=info.address, ray_cpus=info.cpus, ray_nodes=info.nodes, ray_startup_seconds=info.startup_seconds
        )
        t1 = time.perf_counter()
        adapter.prepare(trials, info)
        timing["prepare_seconds"] = time.perf_counter() - t1
        trainable = tune.with_resources(tune.with_parameters(_trainable, adapter=adapter), {"cpu": 1})
        restoring = tune.Tuner.can_restore(str(exp))
        done_before = 0
        if restoring:
            state = _finished_trials(exp)
            done_before = state
        bar = tqdm(
            total=len(trials),
            initial=done_before,
            unit="trial",
            desc=f"{adapter.kind} sweep",
            disable=not progress or not sys.stderr.isatty(),
            dynamic_ncols=True,
        )
        from haql_core._tune_progress import PROGRESS, Progress

        PROGRESS.clear()
        PROGRESS["bar"] = bar
        t2 = time.perf_counter()
        try:
            if restoring:
                tuner = tune.Tuner.restore(
                    str(exp), trainable, resume_unfinished=True, resume_errored=False, restart_errored=retry_failed
                )
            else:
                tuner = tune.Tuner(
                    trainable,
                    param_space={"trial": tune.grid_search(trials)},
                    tune_config=tune.TuneConfig(reuse_actors=True),
                    run_config=tune.RunConfig(
                        name="tune",
                        storage_path=str(out),
                        verbose=0,
                        failure_config=tune.FailureConfig(max_failures=1),
                        callbacks=[Progress()],
                    ),
                )
            grid = tuner.fit()
        finally:
            bar.close()
            timing["trials_run_now"] = PROGRESS.get("now", 0)
            PROGRESS.clear()
        timing["tune_seconds"] = time.perf_counter() - t2
        results = {}
        for r in grid:
            trial = (r.config or {}).get("trial")
            if trial is None:
                continue
            key = json.dumps(trial, sort_keys=True)
            m = r.metrics or {}
            if r.error is not None:
                results[key] = {"status": "error", "error": _one_line(r.error), "rows": []}
            elif m.get("done"):
                results[key] = {
                    "status": "ok",
                    "error": "",
                    "rows": json.loads(m["rows_json"]),
                    "wall_seconds": float(m.get("wall_seconds", 0.0)),
                    "sessions_run": int(m.get("sessions_run", 0)),
                }
        del ray  # imported for the side effect of failing early without Ray
    timing["seconds"] = time.perf_counter() - t0
    ordered = []
    for t in trials:
        r = results.get(json.dumps(t, sort_keys=True), {"status": "unfinished", "error": "", "rows": []})
        ordered.append({"trial": t, **r})
    return ordered, timing


def _finished_trials(exp: Path) -> int:
    """Trials already terminated in a saved experiment (for the progress bar's start)."""
    n = 0
    for f in exp.glob("*/result.json"):
        try:
            if any('"done": true' in line for line in f.read_text().splitlines()):
                n += 1
        except OSError:
            pass
    return n


# --------------------------------------------------------------------------------------------- outputs
def table_rows(adapter: Adapter, results: list[dict], names: list[str]) -> list[dict]:
    """The tidy rows: one per episode of every session of every finished trial, one per failed trial."""
    rows = []
    for r in results:
        t = r["trial"]
        base = {"point": point_id(t["point"]), **{n: t["point"].get(n) for n in names}, "session": t["session"]}
        if r["status"] != "ok":
            rows.append(
                {
                    **base,
                    "configuration": "",
                    "algorithm": "",
                    "episode": None,
                    "steps": None,
                    "truncated": None,
                    "status": r["status"],
                    "error": r["error"],
                }
            )
            continue
        for row in r["rows"]:
            for ep, (steps, trunc) in enumerate(zip(row["steps"], row["truncated"]), 1):
                rows.append(
                    {
                        **base,
                        "configuration": row.get("configuration", ""),
                        "algorithm": row["algorithm"],
                        "episode": ep,
                        "steps": int(steps),
                        "truncated": bool(trunc),
                        "status": "ok",
                        "error": "",
                    }
                )
    return rows


def write_table(out: Path, rows: list[dict]) -> list[Path]:
    """``sweep.csv`` (and ``sweep.parquet`` when pyarrow is installed); returns the files written."""
    import pandas as pd

    df = pd.DataFrame(rows)
    written = [Path(out) / "sweep.csv"]
    df.to_csv(written[0], index=False)
    try:
        import pyarrow  # noqa: F401 - optional

        df.to_parquet(Path(out) / "sweep.parquet", index=False)
        written.append(Path(out) / "sweep.parquet")
    except ImportError:
        pass
    return written


def summarize(adapter: Adapter, results: list[dict], names: list[str], confidence: float = 0.95) -> list[dict]:
    """Per point x configuration x algorithm: the mean steps in the episodes that matter.

    The mean over sessions of each session's mean over those episodes, with a t confidence interval, and the
    sessions whose trial failed.
    """
    from haql_core.stats import describe

    groups: dict = {}
    failed: dict = {}
    for r in results:
        pid = point_id(r["trial"]["point"])
        if r["status"] != "ok":
            failed.setdefault(pid, []).append(r["trial"]["session"])
            continue
        lo, hi = adapter.episodes_that_matter(r["trial"]["point"])
        for row in r["rows"]:
            s = np.asarray(row["steps"], dtype=float)[lo - 1 : hi]
            g = groups.setdefault(
                (pid, row.get("configuration", ""), row["algorithm"]),
                {"point": r["trial"]["point"], "values": [], "episodes": (lo, hi)},
            )
            g["values"].append(float(s.mean()) if s.size else math.nan)
    out = []
    for (pid, conf, alg), g in groups.items():
        v = np.asarray(g["values"])[None, :].T  # (sessions, 1)
        d = describe(v, confidence) if len(v) > 1 else None
        out.append(
            {
                "point": pid,
                **{n: g["point"].get(n) for n in names},
                "configuration": conf,
                "algorithm": alg,
                "episodes": f"{g['episodes'][0]}-{g['episodes'][1]}",
                "sessions": len(v),
                "mean_steps": float(v.mean()),
                "ci_low": float(d.ci_low[0]) if d else math.nan,
                "ci_high": float(d.ci_high[0]) if d else math.nan,
                "failed_sessions": " ".join(map(str, sorted(failed.get(pid, [])))),
            }
        )
    return out


def write_figures(
    out: Path, summary: list[dict], names: list[str], kind: str, sessions: int, confidence: float = 0.95
) -> list[Path]:
    """``fig_<param>.png`` per swept parameter: mean steps in the episodes that matter vs the parameter.

    One line per algorithm (and per combination of the other swept parameters), 95 % t intervals.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    for name in names:
        others = [n for n in names if n != name]
        lines: dict = {}
        for s in summary:
            label = s["algorithm"] + (f" {s['configuration']}" if s["configuration"] else "")
            if others:
                label += " (" + ", ".join(f"{n}={_fmt(s[n])}" for n in others) + ")"
            lines.setdefault(label, []).append(s)
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        numeric = all(isinstance(s[name], (int, float)) for s in summary)
        cats = sorted({s[name] for s in summary}, key=lambda v: (str(type(v)), v))
        for label, ss in sorted(lines.items()):
            ss = sorted(ss, key=lambda s: cats.index(s[name]))
            x = [s[name] if numeric else cats.index(s[name]) for s in ss]
            y = np.array([s["mean_steps"] for s in ss])
            lo = y - np.array([s["ci_low"] for s in ss])
            hi = np.array([s["ci_high"] for s in ss]) - y
            ax.errorbar(x, y, yerr=[np.nan_to_num(lo), np.nan_to_num(hi)], marker="o", capsize=3, label=label)
        if not numeric:
            ax.set_xticks(range(len(cats)), [str(c) for c in cats])
        elif len(cats) > 2 and min(cats) > 0 and max(cats) / min(cats) >= 10:
            ax.set_xscale("log")
            ax.set_xticks(cats, [_fmt(c) for c in cats])
        eps = sorted({s["episodes"] for s in summary})
        ax.set_xlabel(name)
        ax.set_ylabel(f"mean steps per episode, episodes {', '.join(eps)}")
        n = sorted({s["sessions"] for s in summary})
        ax.set_title(
            f"{kind} sweep over {name}: mean of {'/'.join(map(str, n))} sessions, {confidence:.0%} t interval",
            fontsize=9,
        )
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        path = Path(out) / f"fig_{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files.append(path)
    return files
