"""In-process driver of the robot experiment: ``haql-robot run`` and ``haql-robot reproduce`` (Sec. 6.3).

Runs the same core classes as the node graph (simulator core, MCL core, Structure from Exploration,
Heuristic Backpropagation, the tabular learner) in the lockstep order of ARCHITECTURE.md, without ROS:

    haql-robot run --algorithm haql --seed 1 --episodes 10 --max-steps 20000
    haql-robot reproduce --sessions 30 --out results/robot          # 30 x 10 x {q, haql}, resumable

Seeding (STYLE.md, convention 7): session k of a run with root seed S uses
``SeedSequence(S, spawn_key=(k,)).spawn(3)`` for (learner, simulator, MCL); Q-learning and HAQL session k share
those seeds (paired sessions: identical first episodes until HAQL's heuristic kicks in). Results do not
depend on the number of workers.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from dataclasses import asdict
from multiprocessing import get_context
from pathlib import Path

import numpy as np
from haql_core.backend import (
    TaskFailure,
    add_backend_arguments,
    check_backend_arguments,
    ray_imap,
    ray_session,
    report_failures,
)
from haql_core.cli_errors import cli_main, die_with_parent
from haql_core.provenance import git_commit, versions
from haql_core.params import add_config_arguments, config_values

from ..core.learner import LearnerConfig
from ..core.resume import session_done
from ..core.results import write_session
from ..core.session import run_session, robot_session_seeds
from ..core.simulated import make_environment

__all__ = ["compute_session", "main", "run_one_session", "store_session"]


class UsageError(Exception):
    """A user mistake; printed as one line, exit code 2."""


def run_one_session(task: dict) -> dict:
    """Run one session described by ``task`` and write its result files; returns a summary dict.

    ``task`` keys: root, algorithm, session, seed, env, particles, map_yaml, learner (LearnerConfig fields),
    record_paths.
    """
    payload = compute_session(task)
    return store_session(task, payload)


def store_session(task: dict, payload: dict) -> dict:
    """Write a :func:`compute_session` result under ``task["root"]`` (if set); returns the summary dict."""
    res, meta = payload["result"], payload["meta"]
    if task.get("root"):
        write_session(Path(task["root"]), payload["algorithm"], payload["session"], res, meta)
    return {
        "algorithm": payload["algorithm"],
        "session": payload["session"],
        "steps": res.steps.tolist(),
        "wall_seconds": meta["wall_seconds"],
    }


def session_name(task: dict) -> str:
    """``haql session 7``: how a session is named in messages."""
    return f"{task['algorithm']} session {task['session']}"


def compute_session(task: dict) -> dict:
    """Run one session described by ``task`` (see :func:`run_one_session`) without writing anything.

    Returns ``{"algorithm", "session", "result": SessionResult (without the final learner), "meta"}``: what
    :func:`store_session` writes (the Ray backend runs this in its tasks and stores on the driver).
    """
    alg, k, seed = task["algorithm"], int(task["session"]), int(task["seed"])
    lss, sim_seed, mcl_seed = robot_session_seeds(seed, k)
    cfg = LearnerConfig.from_dict({**task["learner"], "algorithm": alg})
    env = make_environment(
        task["env"], sim_seed, mcl_seed, task.get("particles", 10000), task.get("map_yaml", ""), sim=task.get("sim")
    )
    t0 = time.perf_counter()
    try:
        res = run_session(
            env, cfg, np.random.default_rng(lss), session=k, record_paths=tuple(task.get("record_paths", (5,)))
        )
    finally:
        if hasattr(env, "close"):
            env.close()
    wall = time.perf_counter() - t0
    meta = {
        "seed": seed,
        "sim_seed": sim_seed,
        "mcl_seed": mcl_seed,
        "env": task["env"],
        "particles": task.get("particles"),
        "learner": asdict(cfg),
        "sim": task.get("sim", {}),
        "wall_seconds": wall,
    }
    res.learner = None  # not stored; Q tables need not travel back from a Ray worker
    return {"algorithm": alg, "session": k, "result": res, "meta": meta}


def _learner_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("learner (LearnerConfig: Bianchi et al. (2008), Sec. 6.3)")
    add_config_arguments(g, LearnerConfig, exclude=("algorithm",))
    from haql_sim.core import SimConfig

    p.add_argument(
        "--translation-stop",
        choices=("contact", "turnable"),
        default=SimConfig.translation_stop,
        help="simulator: AHEAD/BACK stop at contact (default) or while the robot can still turn (turnable)",
    )
    p.add_argument(
        "--env",
        choices=("sim", "sim-truth", "ideal", "ideal-arena"),
        default="sim",
        help="sim: pybullet simulator + MCL (default); sim-truth: simulator, true pose as estimate; "
        "ideal: perfect localization in an empty box, no simulator; ideal-arena: that model with the "
        "default arena's walls",
    )
    p.add_argument("--particles", type=int, default=10000, help="MCL particles (10,000)")
    p.add_argument(
        "--map",
        default="",
        help="map_server yaml of the arena (default: haql_sim's arena; haql-grid's --map is an ASCII grid instead)",
    )
    p.add_argument("--seed", type=int, default=0, help="root seed")


def _learner_dict(a) -> dict:
    d = config_values(a, LearnerConfig, exclude=("algorithm",))
    LearnerConfig.from_dict(d)  # validate early
    return d


def _sim_dict(a) -> dict:
    """SimConfig fields set on the command line (recorded in config.json and the session files)."""
    return {"translation_stop": a.translation_stop}


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="haql-robot", description="Robot experiment of Bianchi et al. (2008), Sec. 6.3, in-process (no ROS)."
    )
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="one session of one algorithm, printing steps per episode")
    r.add_argument("--algorithm", choices=("q", "haql"), default="haql")
    r.add_argument("--session", type=int, default=0, help="session index (selects the session's seeds)")
    r.add_argument("--out", default="", help="results directory to write the session into (optional)")
    _learner_args(r)
    b = sub.add_parser("reproduce", help="sessions x episodes x {q, haql}, parallel, resumable, then analysis")
    b.add_argument("--sessions", type=int, default=30, help="sessions per algorithm (30)")
    b.add_argument("--algorithms", default="q,haql", help="comma-separated subset of q,haql")
    b.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="parallel processes")
    b.add_argument("--out", default="results/robot", help="results directory")
    b.add_argument("--no-analysis", action="store_true", help="skip the analysis at the end")
    add_backend_arguments(b)
    _learner_args(b)
    return p


def _check_map(path: str) -> None:
    """Refuse a bad ``--map`` before any work (one line naming the file)."""
    if path:
        from haql_core.occupancy_map import MapFormatError, load_map

        try:
            load_map(path)
        except MapFormatError as exc:
            raise UsageError(f"--map: {exc}") from None


def run_settings(a, learner: dict) -> dict:
    """The settings that make a robot run's numbers (seed, environment, particles, map, learner, simulator)."""
    return {
        "seed": a.seed,
        "env": a.env,
        "particles": a.particles,
        "map": a.map,
        "learner": learner,
        "sim": _sim_dict(a),
    }


def _task(a, learner: dict, root, algorithm: str, session: int) -> dict:
    """One session's task for :func:`run_one_session` (the settings, ``map`` spelled ``map_yaml``)."""
    settings = run_settings(a, learner)
    return {"root": root, "algorithm": algorithm, "session": session, "map_yaml": settings.pop("map"), **settings}


def _cmd_run(a) -> int:
    _check_map(a.map)
    task = _task(a, _learner_dict(a), a.out or None, a.algorithm, a.session)
    out = run_one_session(task)
    for i, s in enumerate(out["steps"], 1):
        print(f"episode {i:2d}: {s} steps")
    n = sum(out["steps"])
    print(
        f"{a.algorithm} session {a.session} seed {a.seed}: {n} actions in {out['wall_seconds']:.1f} s "
        f"({n / max(out['wall_seconds'], 1e-9):.0f} actions/s)"
    )
    return 0


def _check_settings(cfg_path: Path, config: dict) -> None:
    """Refuse an output directory whose ``config.json`` is unreadable or was made with other settings."""
    if not cfg_path.exists():
        return
    try:
        old = json.loads(cfg_path.read_text())
        if not isinstance(old, dict):
            raise ValueError("not a JSON object")
    except ValueError as exc:
        raise UsageError(
            f"{cfg_path}: unreadable ({type(exc).__name__}: {str(exc)[:80]}); delete it (the sessions "
            "are checked on their own) or use another --out"
        ) from None
    diff = [k for k in ("seed", "env", "particles", "map") if old.get(k) != config[k]]
    defaults = asdict(LearnerConfig())  # a field missing from an older config.json had its default
    old_learner = {**{k: defaults[k] for k in config["learner"]}, **(old.get("learner") or {})}
    diff += [
        f"learner.{k}"
        for k in sorted(set(old_learner) | set(config["learner"]))
        if old_learner.get(k) != config["learner"].get(k)
    ]
    old_sim = old.get("sim") or {}
    diff += [f"sim.{k}" for k in sorted(set(old_sim) | set(config["sim"])) if old_sim.get(k) != config["sim"].get(k)]
    if diff:
        shown = ", ".join(f"{k} (stored {_lookup(old, k)!r}, now {_lookup(config, k)!r})" for k in diff)
        raise UsageError(f"{cfg_path}: existing results were made with other settings: {shown}; use another --out")


def _lookup(d: dict, key: str):
    for part in key.split("."):
        d = d.get(part) if isinstance(d, dict) else None
    return d


def _expected_meta(task: dict) -> dict:
    """The session meta a stored session of ``task`` must carry (see :func:`haql_learner.core.resume.check_session`)."""
    cfg = LearnerConfig.from_dict({**task["learner"], "algorithm": task["algorithm"]})
    return {
        "seed": task["seed"],
        "env": task["env"],
        "particles": task.get("particles"),
        "sim": task.get("sim", {}),
        "learner": asdict(cfg),
    }


def _cmd_reproduce(a) -> int:
    from tqdm import tqdm

    algs = [s.strip() for s in a.algorithms.split(",") if s.strip()]
    bad = sorted(set(algs) - {"q", "haql"})
    if bad or not algs:
        raise UsageError(f"--algorithms: unknown algorithm(s) {', '.join(bad) or '(none)'}")
    if a.sessions < 1 or a.workers < 1:
        raise UsageError("--sessions and --workers must be >= 1")
    bad_backend = check_backend_arguments(a)
    if bad_backend:
        raise UsageError(bad_backend)
    learner = _learner_dict(a)
    _check_map(a.map)
    if a.particles < 1:
        raise UsageError("--particles must be >= 1")
    root = Path(a.out)
    root.mkdir(parents=True, exist_ok=True)
    config = {
        "command": "haql-robot reproduce",
        "argv": sys.argv[1:],
        "sessions": a.sessions,
        "algorithms": algs,
        **run_settings(a, learner),
        "git_commit": git_commit(),
        "versions": versions(),
    }
    cfg_path = root / "config.json"
    _check_settings(cfg_path, config)
    tmp = cfg_path.with_name(cfg_path.name + ".tmp")
    tmp.write_text(json.dumps(config, indent=1))  # written only now: every input is valid
    tmp.replace(cfg_path)
    # HAQL first: short sessions give early feedback; Q-learning sessions interleave by index.
    tasks = [_task(a, learner, str(root), alg, k) for k in range(a.sessions) for alg in algs]
    todo = [t for t in tasks if not session_done(root, t["algorithm"], t["session"], _expected_meta(t))]
    where = (
        f"on {a.workers} worker(s)"
        if a.backend == "local"
        else f"as Ray tasks ({a.ray_address or f'local instance, {a.workers} CPUs'})"
    )
    print(f"{len(tasks) - len(todo)} of {len(tasks)} sessions already done in {root}; running {len(todo)} {where}")
    t0 = time.perf_counter()
    actions = 0
    failed_file = root / "failed_sessions.json"
    if todo and a.backend == "ray":
        actions, failures = _reproduce_on_ray(todo, a)
        wall = time.perf_counter() - t0
        if failures:
            report_failures("haql-robot", failures)
            failed_file.write_text(json.dumps([f.__dict__ for f in failures], indent=1))
            raise SessionsFailed(
                f"{len(failures)} of {len(tasks)} sessions failed (named above, listed in "
                f"{failed_file}); the others are stored, rerun the same command to retry them"
            )
    elif todo:
        bar = tqdm(total=len(todo), unit="session", desc="sessions", disable=not sys.stderr.isatty())
        if a.workers == 1:
            it = map(run_one_session, todo)
            pool = None
        else:
            pool = get_context("spawn").Pool(a.workers, initializer=die_with_parent, initargs=(signal.SIGKILL,))
            it = pool.imap_unordered(run_one_session, todo)
        try:
            for out in it:
                actions += sum(out["steps"])
                bar.set_postfix_str(f"{out['algorithm']}#{out['session']}: {sum(out['steps'])} steps")
                bar.update()
        finally:
            bar.close()
            if pool is not None:
                pool.terminate()
                pool.join()
    wall = time.perf_counter() - t0
    if failed_file.exists():
        failed_file.unlink()  # every session is stored now
    print(f"done: {actions} actions in {wall:.0f} s ({actions / max(wall, 1e-9):.0f} actions/s over all workers)")
    if not a.no_analysis:
        from .analysis import analyze_path

        report = analyze_path(root, root / "report")
        print(f"report: {report}")
    return 0


class SessionsFailed(Exception):
    """Sessions failed on the Ray backend (named on stderr); exit code 1."""


def _reproduce_on_ray(todo: list[dict], a) -> tuple[int, list[TaskFailure]]:
    """Run the sessions as Ray tasks, storing each result here; returns (actions, failures)."""
    from tqdm import tqdm

    actions, failures = 0, []
    with ray_session(a.ray_address, a.workers) as info:
        print(f"ray: {info.cpus:g} CPUs on {info.nodes} node(s), connected in {info.startup_seconds:.1f} s", flush=True)
        bar = tqdm(total=len(todo), unit="session", desc="sessions", disable=not sys.stderr.isatty())
        try:
            for task, res in ray_imap(compute_session, todo, name=session_name):
                if isinstance(res, TaskFailure):
                    failures.append(res)
                    bar.set_postfix_str(f"{res.name}: failed")
                else:
                    out = store_session(task, res)
                    actions += sum(out["steps"])
                    bar.set_postfix_str(f"{out['algorithm']}#{out['session']}: {sum(out['steps'])} steps")
                bar.update()
        finally:
            bar.close()
    return actions, failures


def _raise_interrupt(*_):
    raise KeyboardInterrupt


@cli_main("haql-robot")
def main(argv=None) -> int:
    """Console entry point ``haql-robot``."""
    a = _parser().parse_args(argv)
    old = signal.signal(signal.SIGTERM, _raise_interrupt)  # SIGTERM like Ctrl-C: stop workers, keep results
    try:
        if a.command == "run":
            return _cmd_run(a)
        return _cmd_reproduce(a)
    except UsageError as exc:
        print(f"haql-robot: error: {exc}", file=sys.stderr)
        return 2
    except SessionsFailed as exc:
        print(f"haql-robot: error: {exc}", file=sys.stderr)
        return 1
    except ValueError as exc:
        print(f"haql-robot: error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        if type(exc).__name__ != "SimError":  # haql_sim.core.SimError: a map or setting the simulator refuses
            raise
        print(f"haql-robot: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("haql-robot: interrupted; finished sessions are kept, rerun the same command to resume", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, old)


def entry() -> None:
    """``console_scripts`` wrapper: exit with :func:`main`'s code."""
    sys.exit(main())


if __name__ == "__main__":
    entry()
