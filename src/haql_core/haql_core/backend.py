"""Execution backends of the experiment runners: the local process pool (default) or Ray (issue 16).

``haql-grid reproduce`` and ``haql-robot reproduce`` take ``--backend {local,ray}`` and
``--ray-address ADDRESS|auto`` (:func:`add_backend_arguments`). With ``local`` nothing here is used beyond the
argument check and Ray is never imported. With ``ray`` every session is one Ray task
(:func:`ray_imap`): the task computes the session from the seed it is given (derived exactly as for the
local pool) and *returns* the result; the driver writes the result files, so the workers of a multi-node
cluster need no shared file system and the files are byte-for-byte those of a local run (only the recorded
wall-clock seconds differ).

* No ``--ray-address``: a local Ray instance with ``--workers`` CPUs is started for the run and stopped after it.
* ``--ray-address auto`` or ``HOST:PORT``: connect to a running cluster (``ray start --head`` ...); every CPU of
  the cluster takes tasks, ``--workers`` is not used. Each node needs the project's setup (``./haql setup``) at
  the same path and ``ray start`` run inside it (``./haql exec ray start ...``), so the tasks import the same code.

A task that fails -- its function raised, or its worker process died (retried once first: a session is
deterministic, so a retry gives the same result) -- is returned as a :class:`TaskFailure` naming the task,
never dropped; the caller reports it.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

__all__ = [
    "BACKENDS",
    "RayRun",
    "TaskFailure",
    "add_backend_arguments",
    "check_backend_arguments",
    "ray_imap",
    "ray_session",
    "report_failures",
]

BACKENDS = ("local", "ray")


def add_backend_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--backend`` and ``--ray-address`` to a command's parser (an argument group of their own)."""
    g = parser.add_argument_group("execution backend (issue 16; README: 'Running on a Ray cluster')")
    g.add_argument(
        "--backend",
        choices=BACKENDS,
        default="local",
        help="local: a process pool on this machine (default, Ray not needed); ray: one Ray task per "
        "session (same seeds, identical results)",
    )
    g.add_argument(
        "--ray-address",
        default=None,
        metavar="ADDRESS|auto",
        help="with --backend ray: a running cluster ('auto' or HOST:PORT of 'ray start --head'); "
        "default: start a local Ray instance with --workers CPUs",
    )


def check_backend_arguments(args: argparse.Namespace) -> str | None:
    """One-line message if the backend arguments do not fit together, else None."""
    if getattr(args, "ray_address", None) and getattr(args, "backend", "local") != "ray":
        return "--ray-address needs --backend ray"
    if getattr(args, "ray_address", None) is not None and not str(args.ray_address).strip():
        return "--ray-address: empty address (give 'auto' or HOST:PORT)"
    return None


@dataclass(frozen=True)
class TaskFailure:
    """A task that did not produce a result: its name and why (one line)."""

    name: str
    error: str


@dataclass
class RayRun:
    """What :func:`ray_session` connected to."""

    address: str
    started_here: bool
    cpus: float
    nodes: int
    startup_seconds: float


def _one_line(exc: BaseException) -> str:
    """``Type: first line of the message`` for a Ray error (its cause when the task itself raised)."""
    cause = getattr(exc, "cause", None)
    if isinstance(cause, BaseException):
        exc = cause
    text = " ".join(str(exc).strip().splitlines()[:1])[:200] if str(exc).strip() else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


class ray_session:  # noqa: N801 - used as a context manager like open()
    """Context manager: ``ray.init`` for a run (a local instance, or ``address``), shut down on exit.

    Connecting to a cluster disconnects on exit and leaves the cluster running. When Ray is already
    initialised in this process (tests, a sweep that runs several phases), it is reused and left running.
    """

    def __init__(self, address: str | None = None, num_cpus: int | None = None):
        self.address = address
        self.num_cpus = num_cpus
        self.info: RayRun | None = None
        self._owned = False

    def __enter__(self) -> RayRun:
        t0 = time.perf_counter()
        try:
            import ray
        except ImportError:
            raise RuntimeError(
                "--backend ray: Ray is not installed (run ./haql setup; requirements.txt pins it)"
            ) from None
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {
                "include_dashboard": False,
                "logging_level": "WARNING",
                "log_to_driver": bool(os.environ.get("HAQL_RAY_LOGS")),
            }
            if self.address:
                kwargs["address"] = self.address
            else:
                kwargs["num_cpus"] = int(self.num_cpus or os.cpu_count() or 1)
            # The workers import the project from the driver's environment (PYTHONPATH of install/setup.bash).
            try:
                ctx = ray.init(**kwargs)
            except ConnectionError as exc:
                raise RuntimeError(f"--ray-address {self.address}: cannot connect ({_one_line(exc)})") from None
            self._owned = True
            address = getattr(ctx, "address_info", {}).get("address", self.address or "local")
        else:
            address = "already initialised"
        res = ray.cluster_resources()
        self.info = RayRun(
            address=str(address),
            started_here=self._owned and not self.address,
            cpus=float(res.get("CPU", 0)),
            nodes=len([n for n in ray.nodes() if n.get("Alive")]),
            startup_seconds=time.perf_counter() - t0,
        )
        return self.info

    def __exit__(self, *exc) -> None:
        if self._owned:
            import ray

            ray.shutdown()


def ray_imap(
    fn: Callable[[Any], Any], tasks: Iterable[Any], *, name: Callable[[Any], str] = str, max_retries: int = 1
) -> Iterator[tuple[Any, Any]]:
    """Run ``fn(task)`` for every task as Ray tasks (1 CPU each); yield ``(task, result)`` as each finishes.

    ``result`` is a :class:`TaskFailure` when the task raised or its worker died (after ``max_retries``
    retries of a dead worker). Ray must be initialised (:func:`ray_session`). On ``KeyboardInterrupt`` (or
    when the consumer stops early) the unfinished tasks are cancelled.
    """
    import ray

    remote = ray.remote(num_cpus=1, max_retries=max_retries)(fn)
    pending = {}
    for t in tasks:
        pending[remote.remote(t)] = t
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=0.5)  # timeout: Ctrl-C gets through
            for ref in ready:
                task = pending.pop(ref)
                try:
                    result = ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - RayTaskError, WorkerCrashedError, ...: reported by name
                    result = TaskFailure(name(task), _one_line(exc))
                yield task, result
    finally:
        for ref in pending:
            try:
                ray.cancel(ref, force=True)
            except Exception:  # noqa: BLE001 - best effort; the instance is shut down next
                pass


def report_failures(prog: str, failures: list[TaskFailure]) -> None:
    """Name every failed task on stderr, one line each."""
    for f in failures:
        print(f"{prog}: error: {f.name} failed: {f.error}", file=sys.stderr, flush=True)
