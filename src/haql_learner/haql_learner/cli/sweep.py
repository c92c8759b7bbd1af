"""``haql-sweep``: parameter sweeps of the grid experiments (Sec. 6.2) and the robot experiment (Sec. 6.3) on Ray Tune.

    haql-sweep robot --param eta=1,2,5,10,20 --sessions 30 --algorithms haql --out results/sweep_eta
    haql-sweep robot --param eta=1,2,5,10,20 --sessions 30 --algorithms haql --out results/sweep_eta --report eta=5
    haql-sweep grid 6.2.1 --param eta=1,10 --sessions 10 --episodes 200 --out results/sweep_grid

The engine (trials, resume, failures, table, figures) is :mod:`haql_core.sweep`; the grid adapter is
:mod:`haql_core.experiments.sweep_grid`; the robot adapter is here. Base settings are the options of
``haql-grid reproduce`` / ``haql-robot reproduce``; ``--param NAME=V1,V2,...`` (repeatable) sweeps a setting.

Robot sweeps over heuristic-only parameters (eta, visit_threshold, min_moves, heuristic_connectivity,
heuristic_tie_break): episodes 1 to acceleration_episode - 1 do not depend on them (pi^H is built at the end of
episode 4 and used from episode 5), so HAQL session k runs them once, the checkpoint (learner, structure records,
simulator and MCL random streams) is stored in ``<out>/prefixes/``, and each point continues from it
(``run_session(resume=True)`` rebuilds pi^H with the point's settings) -- the same episodes as a whole session
with those settings. Q-learning does not use the heuristic: its sessions run once (``<out>/shared/``) and
serve every point. Any other parameter runs whole sessions per point.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from haql_core.cli_errors import cli_main
from haql_core.provenance import git_commit, versions
from haql_core.sweep import (
    Adapter,
    SweepError,
    SweepParam,
    check_settings,
    parse_params,
    point_id,
    points,
    run_sweep,
    summarize,
    table_rows,
    write_figures,
    write_table,
)

from ..core.learner import LearnerConfig
from ..core.results import session_path, write_session
from ..core.resume import check_session
from ..core.session import run_session, robot_session_seeds
from ..core.simulated import make_environment
from . import driver

PROG = "haql-sweep"
HEURISTIC_ONLY = ("eta", "visit_threshold", "min_moves", "heuristic_connectivity", "heuristic_tie_break")


def _learner_check(base: dict, name: str):
    def check(v):
        LearnerConfig.from_dict({**base, name: v})

    return check


def robot_params(base_learner: dict) -> dict[str, SweepParam]:
    """The robot experiment's sweepable settings: LearnerConfig fields, particles, translation_stop."""
    table = {}
    for f, default in asdict(LearnerConfig()).items():
        if f == "algorithm":
            continue
        kind = type(default)
        table[f] = SweepParam(
            f,
            kind,
            _learner_check(base_learner, f),
            choices=(4, 8)
            if f == "heuristic_connectivity"
            else ("order", "wall")
            if f == "heuristic_tie_break"
            else (),
            heuristic_only=f in HEURISTIC_ONLY,
        )

    def positive(v):
        if v < 1:
            raise ValueError("must be >= 1")

    table["particles"] = SweepParam("particles", int, positive)
    table["translation_stop"] = SweepParam("translation_stop", str, choices=("contact", "turnable"))
    return table


def _prefix_task(task: dict) -> bytes:
    """HAQL episodes 1 .. acceleration_episode - 1 of one session; the checkpoint file's bytes."""
    k, seed = int(task["session"]), int(task["seed"])
    lss, sim_seed, mcl_seed = robot_session_seeds(seed, k)
    cfg = LearnerConfig.from_dict(
        {**task["learner"], "algorithm": "haql", "episodes": task["learner"]["acceleration_episode"] - 1}
    )
    env = make_environment(task["env"], sim_seed, mcl_seed, task["particles"], task["map_yaml"], sim=task["sim"])
    with tempfile.TemporaryDirectory() as tmp:
        ck = Path(tmp) / "prefix.npz"
        try:
            run_session(env, cfg, np.random.default_rng(lss), session=k, record_paths=(), checkpoint=ck)
        finally:
            if hasattr(env, "close"):
                env.close()
        return ck.read_bytes()


def _atomic_bytes(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    tmp.replace(path)


def _steps_of(js: Path) -> dict:
    doc = json.loads(js.read_text())
    return {
        "algorithm": doc["algorithm"],
        "steps": [int(e["steps"]) for e in doc["episodes"]],
        "truncated": [bool(e["truncated"]) for e in doc["episodes"]],
    }


@dataclass
class RobotSweep(Adapter):
    """Adapter of the robot experiment (see the module docstring)."""

    names: tuple = ()
    failures: dict | None = None

    @property
    def heuristic_only(self) -> bool:
        """Every swept parameter acts only from the acceleration episode on."""
        return all(n in HEURISTIC_ONLY for n in self.names)

    def _task(self, point: dict, algorithm: str, k: int, root: Path | None) -> dict:
        s = self.settings
        learner = {**s["learner"], **{n: v for n, v in point.items() if n in s["learner"]}}
        sim = {**s["sim"], **({"translation_stop": point["translation_stop"]} if "translation_stop" in point else {})}
        return {
            "root": str(root) if root else None,
            "algorithm": algorithm,
            "session": k,
            "seed": s["seed"],
            "env": s["env"],
            "particles": point.get("particles", s["particles"]),
            "map_yaml": s["map"],
            "learner": learner,
            "sim": sim,
        }

    def episodes_that_matter(self, point: dict) -> tuple[int, int]:
        """Table III's episodes: acceleration_episode to 4 later (5-9 with the defaults)."""
        acc = int(point.get("acceleration_episode", self.settings["learner"]["acceleration_episode"]))
        eps = int(point.get("episodes", self.settings["learner"]["episodes"]))
        return acc, max(acc, min(eps, acc + 4))

    def prepare(self, trials: list[dict], backend_info) -> None:
        """Heuristic-only sweeps: episode-4 checkpoints of HAQL and whole Q-learning sessions, once per session."""
        from haql_core.backend import TaskFailure, ray_imap
        from tqdm import tqdm

        self.failures = {}
        if not self.heuristic_only:
            return
        out = Path(self.out)
        sessions = sorted({t["session"] for t in trials})
        jobs = []
        if "haql" in self.settings["algorithms"]:
            for k in sessions:
                p = out / "prefixes" / f"haql_{k:03d}.npz"
                if not _valid_npz(p):
                    jobs.append(("prefix", k, self._task({}, "haql", k, None)))
        if "q" in self.settings["algorithms"]:
            for k in sessions:
                t = self._task({}, "q", k, out / "shared")
                if not (
                    session_path(out / "shared", "q", k).exists()
                    and not check_session(out / "shared", "q", k, driver._expected_meta(t))
                ):
                    jobs.append(("q", k, t))
        if not jobs:
            return
        print(
            f"{PROG}: {len(jobs)} shared task(s) first: HAQL episodes 1-"
            f"{self.settings['learner']['acceleration_episode'] - 1} checkpoints and Q-learning sessions",
            file=sys.stderr,
            flush=True,
        )
        bar = tqdm(total=len(jobs), unit="task", desc="shared", disable=not sys.stderr.isatty())
        try:
            for job, res in ray_imap(_shared_job, jobs, name=lambda j: f"{j[0]} of session {j[1]}"):
                kind, k, task = job
                if isinstance(res, TaskFailure):
                    self.failures[(kind, k)] = res.error
                    print(f"{PROG}: error: {res.name} failed: {res.error}", file=sys.stderr, flush=True)
                elif kind == "prefix":
                    _atomic_bytes(out / "prefixes" / f"haql_{k:03d}.npz", res)
                else:
                    driver.store_session(task, res)
                bar.update()
        finally:
            bar.close()

    def trial(self, trial: dict) -> dict:
        """Every algorithm of one session at one point (branched, shared or whole; stored sessions reused)."""
        point, k = trial["point"], int(trial["session"])
        out = Path(self.out)
        root = out / "points" / point_id(point)
        rows, ran = [], 0
        for alg in self.settings["algorithms"]:
            task = self._task(point, alg, k, root)
            js = session_path(root, alg, k)
            if alg == "q" and self.heuristic_only:
                if (("q", k)) in (self.failures or {}):
                    raise RuntimeError(f"Q-learning session {k} failed: {self.failures[('q', k)]}")
                shared = session_path(out / "shared", "q", k)
                _link(shared, js)
                _link(shared.with_suffix(".npz"), js.with_suffix(".npz"))
            elif js.exists() and not check_session(root, alg, k, driver._expected_meta(task)):
                pass  # stored by an interrupted run of this trial
            elif alg == "haql" and self.heuristic_only:
                if ("prefix", k) in (self.failures or {}):
                    raise RuntimeError(
                        f"episode-{task['learner']['acceleration_episode'] - 1} checkpoint of "
                        f"session {k} failed: {self.failures[('prefix', k)]}"
                    )
                self._branch(task, out / "prefixes" / f"haql_{k:03d}.npz")
                ran += 1
            else:
                driver.store_session(task, driver.compute_session(task))
                ran += 1
            rows.append(_steps_of(js))
        return {"rows": rows, "sessions_run": ran}

    def _branch(self, task: dict, prefix: Path) -> None:
        """HAQL from the shared checkpoint with the point's settings; written like a whole session."""
        k, seed = int(task["session"]), int(task["seed"])
        lss, sim_seed, mcl_seed = robot_session_seeds(seed, k)
        cfg = LearnerConfig.from_dict({**task["learner"], "algorithm": "haql"})
        env = make_environment(task["env"], sim_seed, mcl_seed, task["particles"], task["map_yaml"], sim=task["sim"])
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            ck = Path(tmp) / "branch.npz"
            shutil.copy(prefix, ck)
            try:
                res = run_session(
                    env, cfg, np.random.default_rng(lss), session=k, record_paths=(5,), checkpoint=ck, resume=True
                )
            finally:
                if hasattr(env, "close"):
                    env.close()
        meta = {
            "seed": seed,
            "sim_seed": sim_seed,
            "mcl_seed": mcl_seed,
            "env": task["env"],
            "particles": task["particles"],
            "learner": asdict(cfg),
            "sim": task["sim"],
            "wall_seconds": time.perf_counter() - t0,
            "branched_from": str(prefix.name),
        }
        write_session(Path(task["root"]), "haql", k, res, meta)


def _shared_job(job):
    kind, _, task = job
    return _prefix_task(task) if kind == "prefix" else driver.compute_session(task)


def _valid_npz(p: Path) -> bool:
    if not p.exists():
        return False
    try:
        with np.load(p, allow_pickle=False) as z:
            for n in z.files:
                z[n]
        return True
    except Exception:  # noqa: BLE001 - a torn file is recomputed
        return False


def _link(src: Path, dst: Path) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    if dst.exists():
        dst.unlink()
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy(src, dst)


# ------------------------------------------------------------------------------------------------ command
def _parser() -> argparse.ArgumentParser:
    from haql_core.experiments import reproduce_cli

    p = argparse.ArgumentParser(
        prog=PROG,
        description="Parameter sweeps on Ray Tune (issue 16): a grid of "
        "parameter values x sessions, resumable, one tidy table, a figure per parameter.",
    )
    sub = p.add_subparsers(dest="kind", required=True)
    r = sub.add_parser("robot", help="the robot experiment of Sec. 6.3 (in-process driver)")
    r.add_argument("--sessions", type=int, default=30, help="sessions per point and algorithm (30)")
    r.add_argument("--algorithms", default="q,haql", help="comma-separated subset of q,haql")
    r.add_argument("--out", default="results/sweep_robot", help="results directory")
    driver._learner_args(r)
    g = sub.add_parser("grid", help="the grid-world experiments of Sec. 6.2")
    reproduce_cli._add_arguments(g)
    g.set_defaults(out=Path("results/sweep_grid"))
    for q in (r, g):
        q.add_argument(
            "--param",
            action="append",
            default=[],
            metavar="NAME=V1,V2,...",
            help="a swept setting and its values (repeatable); the grid of all combinations is run",
        )
        q.add_argument(
            "--report",
            default="",
            metavar="POINT",
            help="also write the Table III / Sec. 6.2 report of one point, e.g. eta=5",
        )
        q.add_argument("--retry-failed", action="store_true", help="run the trials that failed before again")
        if q is r:
            q.add_argument(
                "--workers",
                type=int,
                default=os.cpu_count() or 1,
                help="CPUs of the local Ray instance (not used with --ray-address)",
            )
            q.add_argument(
                "--ray-address",
                default=None,
                metavar="ADDRESS|auto",
                help="a running Ray cluster ('auto' or HOST:PORT); default: a local Ray instance",
            )
            q.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def _robot(a) -> tuple[Adapter, dict, list[dict]]:
    algs = [s.strip() for s in a.algorithms.split(",") if s.strip()]
    bad = sorted(set(algs) - {"q", "haql"})
    if bad or not algs:
        raise SweepError(f"--algorithms: unknown algorithm(s) {', '.join(bad) or '(none)'}")
    if a.sessions < 1 or a.workers < 1:
        raise SweepError("--sessions and --workers must be >= 1")
    if a.particles < 1:
        raise SweepError("--particles must be >= 1")
    try:
        learner = driver._learner_dict(a)
    except ValueError as exc:
        raise SweepError(str(exc)) from None
    try:
        driver._check_map(a.map)
    except driver.UsageError as exc:
        raise SweepError(str(exc)) from None
    params = parse_params(a.param, robot_params(learner))
    settings = {
        "kind": "robot",
        "params": {k: list(v) for k, v in params.items()},
        "sessions": a.sessions,
        "algorithms": algs,
        **driver.run_settings(a, learner),
    }
    adapter = RobotSweep(kind="robot", out=str(Path(a.out).resolve()), settings=settings, names=tuple(params))
    return adapter, params, settings


def _report_robot(adapter: RobotSweep, point: dict, out: Path) -> Path:
    from .analysis import analyze_path

    root = out / "points" / point_id(point)
    s = adapter.settings
    t = adapter._task(point, "haql", 0, root)
    config = {
        "command": "haql-sweep robot (point " + point_id(point) + ")",
        "sessions": s["sessions"],
        "algorithms": s["algorithms"],
        "seed": s["seed"],
        "env": s["env"],
        "particles": t["particles"],
        "map": s["map"],
        "learner": t["learner"],
        "sim": t["sim"],
        "git_commit": git_commit(),
        "versions": versions(),
    }
    (root / "config.json").write_text(json.dumps(config, indent=1))
    return analyze_path(root, root / "report")


def _check_point(text: str, params: dict, table_names) -> dict:
    want = {}
    for item in text.split(","):
        name, _, value = item.partition("=")
        name = name.strip().replace("-", "_")
        if name not in params:
            raise SweepError(f"--report {text}: {name!r} is not a swept parameter ({', '.join(params)})")
        match = [v for v in params[name] if str(v) == value.strip() or (isinstance(v, float) and _float_eq(v, value))]
        if not match:
            raise SweepError(
                f"--report {text}: {name}={value} is not a value of the sweep ({', '.join(map(str, params[name]))})"
            )
        want[name] = match[0]
    if set(want) != set(params):
        raise SweepError(f"--report {text}: give a value for every swept parameter ({', '.join(params)})")
    return {n: want[n] for n in params}


def _float_eq(v: float, text: str) -> bool:
    try:
        return float(text) == v
    except ValueError:
        return False


def run(a) -> int:
    """Run the parsed ``haql-sweep`` command; returns the exit code."""
    if a.kind == "robot":
        adapter, params, settings = _robot(a)
        sessions = a.sessions
    else:
        from haql_core.experiments.sweep_grid import grid_adapter

        if getattr(a, "backend", "local") != "local":
            raise SweepError("--backend: a sweep always runs on Ray Tune (use --ray-address for a cluster)")
        adapter, params, settings = grid_adapter(a)
        sessions = a.sessions
    point = _check_point(a.report, params, None) if a.report else None
    out = Path(adapter.out)
    check_settings(out, settings)
    trials = [{"point": pt, "session": k} for pt in points(params) for k in range(sessions)]
    n_pts = len(trials) // sessions
    print(
        f"{PROG}: {adapter.kind} sweep, {n_pts} point(s) x {sessions} sessions = {len(trials)} trials into {out}",
        flush=True,
    )
    try:
        results, timing = run_sweep(
            adapter,
            trials,
            retry_failed=a.retry_failed,
            progress=not a.no_progress,
            address=a.ray_address,
            workers=a.workers,
        )
    except KeyboardInterrupt:
        print(
            f"{PROG}: interrupted; finished trials are kept in {out}/tune, rerun the same command to resume",
            file=sys.stderr,
        )
        return 130
    names = list(params)
    rows = table_rows(adapter, results, names)
    files = write_table(out, rows)
    summary = summarize(adapter, results, names)
    import pandas as pd

    pd.DataFrame(summary).to_csv(out / "summary.csv", index=False)
    figs = write_figures(out, summary, names, adapter.kind, sessions) if summary else []
    failed = [r for r in results if r["status"] == "error"]
    unfinished = [r for r in results if r["status"] == "unfinished"]
    for r in failed:
        print(
            f"{PROG}: error: trial {point_id(r['trial']['point'])} session {r['trial']['session']} failed: "
            f"{r['error']}",
            file=sys.stderr,
        )
    timing.update(
        trials=len(trials),
        ok=len(results) - len(failed) - len(unfinished),
        failed=len(failed),
        unfinished=len(unfinished),
    )
    with open(out / "runs.jsonl", "a") as f:
        f.write(
            json.dumps(
                {"started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "argv": sys.argv[1:], **timing}
            )
            + "\n"
        )
    for s in summary:
        print(
            f"  {s['point']:<28} {s['algorithm'] + (' ' + s['configuration'] if s['configuration'] else ''):<28}"
            f" episodes {s['episodes']}: {s['mean_steps']:10.1f} steps  "
            f"[{s['ci_low']:.1f}, {s['ci_high']:.1f}]  n={s['sessions']}"
        )
    print(
        f"{PROG}: {timing['ok']} of {len(trials)} trials done ({timing['failed']} failed, "
        f"{timing['unfinished']} unfinished; {timing['trials_run_now']} trials run now) in "
        f"{timing['seconds']:.0f} s (Ray start {timing['ray_startup_seconds']:.1f} s, shared "
        f"{timing['prepare_seconds']:.0f} s, trials {timing['tune_seconds']:.0f} s on {timing['ray_cpus']:g} CPUs); "
        f"table {files[0]}, figures {', '.join(str(f) for f in figs)}"
    )
    if point is not None:
        pid = point_id(point)
        missing = [r for r in results if point_id(r["trial"]["point"]) == pid and r["status"] != "ok"]
        if missing:
            print(
                f"{PROG}: error: --report {pid}: {len(missing)} trial(s) of this point are not done "
                f"(sessions {', '.join(str(r['trial']['session']) for r in missing)})",
                file=sys.stderr,
            )
            return 1
        if a.kind == "robot":
            rep = _report_robot(adapter, point, out)
        else:
            from haql_core.experiments.sweep_grid import report_point

            rep = report_point(adapter, point)
        print(f"report of {pid}: {rep}")
    return 1 if failed or unfinished else 0


@cli_main(PROG)
def main(argv=None) -> int:
    """Console entry point ``haql-sweep``."""
    a = _parser().parse_args(argv)
    try:
        return run(a)
    except SweepError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2


def entry() -> None:
    """``console_scripts`` wrapper: exit with :func:`main`'s code."""
    sys.exit(main())


if __name__ == "__main__":
    entry()
