"""Parallel, resumable, deterministic execution of experiment sessions.

* **Seeds** (STYLE.md, convention 7): session ``i`` of configuration ``c`` of experiment ``e`` uses
  ``SeedSequence(seed, spawn_key=(e, c.seed_index, i))`` -- exactly the ``i``-th child of
  ``SeedSequence(seed).spawn(...)[e].spawn(...)[c]``. Q-learning and HAQL of the same session share the
  seed; results never depend on the number or order of workers.
* **Resume**: every finished session is written at once (atomically) to
  ``<out>/<experiment>/sessions/<config>/<algorithm>_<i>.npz`` together with a key hashing its protocol,
  parameters and seed. A rerun skips sessions whose file has the same key, so an interrupted run continues
  where it stopped and gives identical results; a file with a different key is an error (other settings
  were used in that directory).
* **Parallelism**: a ``multiprocessing`` pool (default: all cores) with a tqdm progress bar; longest
  sessions are started first. ``backend="ray"`` runs each session as a Ray task instead
  (:mod:`haql_core.backend`): the task computes the session (:func:`compute`) and the driver stores it, so the
  files equal a local run's; a failed session is named in :class:`SessionsFailed` after the others finished.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import os
import signal
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from haql_core.cli_errors import die_with_parent
from haql_core.rng import child_seed

from .protocols import Config, ExperimentSpec, SessionRecord, run_session

__all__ = [
    "ResultsMismatch",
    "SessionTask",
    "SessionsFailed",
    "compute",
    "load_sessions",
    "plan_tasks",
    "run_tasks",
    "session_seed",
    "task_name",
]

FORMAT_VERSION = 1


class ResultsMismatch(RuntimeError):
    """A stored session was produced with other settings than the ones requested."""


class SessionsFailed(RuntimeError):
    """Sessions that failed on the Ray backend; the other sessions are stored.

    ``failures``: the :class:`haql_core.backend.TaskFailure` of each failed session.
    """

    def __init__(self, failures):
        self.failures = list(failures)
        super().__init__(f"{len(self.failures)} session(s) failed: " + ", ".join(f.name for f in self.failures))


def session_seed(root_seed: int, experiment_index: int, seed_index: int, session: int) -> np.random.SeedSequence:
    """Seed of one session: ``SeedSequence(root_seed, spawn_key=(experiment, configuration, session))``."""
    return child_seed(root_seed, experiment_index, seed_index, session)


@dataclass(frozen=True)
class SessionTask:
    """One session to run: where it is stored and everything that determines its result."""

    experiment: str
    config: Config
    algorithm: str
    index: int
    root_seed: int
    experiment_index: int
    path: str

    @property
    def seed(self) -> np.random.SeedSequence:
        """The session's seed sequence."""
        return session_seed(self.root_seed, self.experiment_index, self.config.seed_index, self.index)

    @property
    def key(self) -> str:
        """Hash of protocol, parameters, algorithm and seed: equal keys mean equal results."""
        blob = json.dumps(
            {
                "v": FORMAT_VERSION,
                "protocol": self.config.protocol.digest(),
                "params": self.config.params,
                "algorithm": self.algorithm,
                "seed": [self.root_seed, self.experiment_index, self.config.seed_index, self.index],
            },
            sort_keys=True,
        )
        return hashlib.sha256(blob.encode()).hexdigest()[:24]

    @property
    def cost(self) -> float:
        """Rough relative run time, for longest-first scheduling."""
        return self.config.protocol.episodes * (3.0 if self.config.protocol.changed_world else 1.0)


def session_path(out: Path, experiment: str, config: str, algorithm: str, index: int) -> Path:
    """File of one finished session."""
    return Path(out) / experiment / "sessions" / config / f"{algorithm}_{index:03d}.npz"


def plan_tasks(specs: list[ExperimentSpec], root_seed: int, out: Path) -> list[SessionTask]:
    """Every session of ``specs``, in a fixed order."""
    tasks = []
    for spec in specs:
        for cfg in spec.configs:
            for algo in cfg.algorithms:
                for i in range(spec.sessions):
                    p = session_path(out, spec.name, cfg.name, algo, i)
                    tasks.append(SessionTask(spec.name, cfg, algo, i, int(root_seed), spec.seed_index, str(p)))
    return tasks


_SESSION_ARRAYS = ("steps", "truncated", "heuristic_policy", "key", "seconds", "meta")


def _stored_key(path: Path) -> str | None:
    """The settings key of a stored session whose every array loads; None (file moved aside) if it is corrupt."""
    try:
        with np.load(path) as z:
            for name in _SESSION_ARRAYS:
                z[name]  # decompress everything: a torn or truncated file fails here, not in the analysis
            return str(z["key"])
    except Exception as exc:  # noqa: BLE001 - BadZipFile, EOFError, KeyError, ValueError, zlib.error, ...
        why = " ".join(str(exc).split())[:120] or type(exc).__name__
        dest = quarantine(path)
        print(
            f"warning: {path}: unreadable session result ({why}); moved to {dest}, running the session again",
            file=sys.stderr,
            flush=True,
        )
        return None


def quarantine(path: Path) -> Path:
    """Move a corrupt result file to ``corrupt/`` next to it (never deleted: it may be wanted); return the new path."""
    path = Path(path)
    dest_dir = path.parent / "corrupt"
    dest_dir.mkdir(exist_ok=True)
    dest = dest_dir / path.name
    n = 1
    while dest.exists():
        dest = dest_dir / f"{path.stem}.{n}{path.suffix}"
        n += 1
    os.replace(path, dest)
    return dest


def _save(task: SessionTask, rec: SessionRecord, seconds: float) -> None:
    path = Path(task.path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
    np.savez_compressed(
        tmp,
        steps=rec.steps,
        truncated=rec.truncated,
        heuristic_policy=rec.heuristic_policy,
        key=np.str_(task.key),
        seconds=np.float64(seconds),
        meta=np.str_(
            json.dumps(
                {
                    "experiment": task.experiment,
                    "config": task.config.name,
                    "algorithm": task.algorithm,
                    "session": task.index,
                    "seed": [task.root_seed, task.experiment_index, task.config.seed_index, task.index],
                    "params": task.config.params,
                    "protocol": {k: v for k, v in asdict(task.config.protocol).items() if "world" not in k},
                }
            )
        ),
    )
    os.replace(tmp, path)


def compute(task: SessionTask) -> tuple[SessionRecord, float]:
    """Run one session without storing it. Returns (record, seconds)."""
    t0 = time.perf_counter()
    rec = run_session(task.config.protocol, task.algorithm, task.config.params, task.seed)
    return rec, time.perf_counter() - t0


def execute(task: SessionTask) -> tuple[str, int, float]:
    """Run one session and store it. Returns (path, total steps, seconds)."""
    rec, dt = compute(task)
    _save(task, rec, dt)
    return task.path, int(rec.steps.sum()), dt


def task_name(task: SessionTask) -> str:
    """``6.2.1 room_3 haql session 7``: how a session is named in messages."""
    return f"{task.experiment} {task.config.name} {task.algorithm} session {task.index}"


def _worker_init() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and terminates the pool
    die_with_parent(signal.SIGKILL)  # a parent killed with SIGKILL must not leave workers running


def pending_tasks(tasks: list[SessionTask]) -> list[SessionTask]:
    """Tasks without a valid stored result. Raises ResultsMismatch on a file made with other settings."""
    todo = []
    for t in tasks:
        p = Path(t.path)
        if not p.exists():
            todo.append(t)
            continue
        key = _stored_key(p)
        if key is None:
            todo.append(t)
        elif key != t.key:
            raise ResultsMismatch(
                f"{p}: stored session was produced with other settings (seed, parameters, episodes or maps); "
                f"use another --out directory or delete {p.parent.parent.parent}"
            )
    return todo


def run_tasks(
    tasks: list[SessionTask],
    workers: int = 0,
    progress: bool = True,
    backend: str = "local",
    ray_address: str | None = None,
) -> dict:
    """Run the tasks without a stored result, in parallel, storing each as it finishes.

    Args:
        tasks: from :func:`plan_tasks`.
        workers: worker processes (0 = all cores; 1 = run in this process); with ``backend="ray"`` the CPUs of
            the local Ray instance (not used with ``ray_address``).
        progress: show a tqdm progress bar.
        backend: ``"local"`` (process pool) or ``"ray"`` (one Ray task per session, :mod:`haql_core.backend`).
        ray_address: a running Ray cluster (``"auto"``, ``HOST:PORT``); None starts a local instance.

    Returns:
        dict with ``ran`` (sessions run now), ``skipped`` (already stored), ``steps`` (actions executed
        now), ``seconds`` (wall clock).

    Raises:
        KeyboardInterrupt: after terminating the workers; finished sessions stay stored.
        SessionsFailed: (Ray backend) after every other session finished and was stored.
    """
    todo = pending_tasks(tasks)
    todo.sort(key=lambda t: -t.cost)  # stable: same-cost tasks keep the plan order
    workers = workers or os.cpu_count() or 1
    if backend == "ray":
        return _run_ray(tasks, todo, workers, progress, ray_address)
    t0 = time.perf_counter()
    total_steps = 0
    bar = tqdm(total=len(todo), unit="session", disable=not progress or not todo, dynamic_ncols=True)
    try:
        if workers == 1 or len(todo) <= 1:
            for t in todo:
                bar.set_description(f"{t.experiment} {t.config.name} {t.algorithm}")
                _, steps, _ = execute(t)
                total_steps += steps
                bar.update()
        else:
            ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
            with ctx.Pool(min(workers, len(todo)), initializer=_worker_init) as pool:
                try:
                    for _, steps, _ in pool.imap_unordered(execute, todo, chunksize=1):
                        total_steps += steps
                        bar.update()
                except BaseException:
                    pool.terminate()
                    raise
    finally:
        bar.close()
    return {
        "ran": len(todo),
        "skipped": len(tasks) - len(todo),
        "steps": total_steps,
        "seconds": time.perf_counter() - t0,
    }


def _run_ray(
    tasks: list[SessionTask], todo: list[SessionTask], workers: int, progress: bool, address: str | None
) -> dict:
    """:func:`run_tasks` on Ray: the tasks compute, this process stores (see :mod:`haql_core.backend`)."""
    from haql_core.backend import TaskFailure, ray_imap, ray_session

    t0 = time.perf_counter()
    total_steps = 0
    failures = []
    info = None
    if todo:
        with ray_session(address, workers) as info:
            t_start = time.perf_counter()
            bar = tqdm(
                total=len(todo), unit="session", disable=not progress or not sys.stderr.isatty(), dynamic_ncols=True
            )
            try:
                for task, res in ray_imap(compute, todo, name=task_name):
                    if isinstance(res, TaskFailure):
                        failures.append(res)
                    else:
                        rec, dt = res
                        _save(task, rec, dt)
                        total_steps += int(rec.steps.sum())
                    bar.update()
            finally:
                bar.close()
            t_sessions = time.perf_counter() - t_start
    out = {
        "ran": len(todo) - len(failures),
        "skipped": len(tasks) - len(todo),
        "steps": total_steps,
        "seconds": time.perf_counter() - t0,
        "backend": "ray",
    }
    if info is not None:
        out.update(
            ray_address=info.address,
            ray_cpus=info.cpus,
            ray_nodes=info.nodes,
            ray_startup_seconds=info.startup_seconds,
            ray_session_seconds=t_sessions,
        )
    if failures:
        raise SessionsFailed(failures)
    return out


def load_sessions(spec: ExperimentSpec, out: Path) -> dict:
    """Stored sessions of ``spec`` as arrays.

    Returns:
        ``{config_name: {algorithm: {"steps": int64[sessions, episodes], "truncated": bool[...],
        "heuristic_policy": int8[sessions, S] or empty, "seconds": float64[sessions]}}}``.
    """
    data: dict = {}
    for cfg in spec.configs:
        data[cfg.name] = {}
        for algo in cfg.algorithms:
            steps, trunc, pol, secs = [], [], [], []
            for i in range(spec.sessions):
                p = session_path(out, spec.name, cfg.name, algo, i)
                try:
                    with np.load(p) as z:
                        steps.append(z["steps"])
                        trunc.append(z["truncated"])
                        pol.append(z["heuristic_policy"])
                        secs.append(float(z["seconds"]))
                except Exception as exc:  # noqa: BLE001 - name the file, say what to do
                    raise ValueError(
                        f"{p}: unreadable session result ({type(exc).__name__}); delete it and rerun the same command"
                    ) from None
            data[cfg.name][algo] = {
                "steps": np.stack(steps),
                "truncated": np.stack(trunc),
                "heuristic_policy": np.stack(pol),
                "seconds": np.array(secs),
            }
    return data
