"""Test harness for ROS node tests: nodes run as separate processes (our launch_testing).

- :class:`NodeProcess` starts one executable (resolved like ``ros2 run`` via ``haql-ros2-run``,
  or a helper script), captures its output to a log file, and stops it SIGINT -> SIGTERM -> SIGKILL.
- :class:`RosTestEnv` owns one ROS domain id (claimed with :func:`haql_ros.domain.claim_domain_id`),
  an in-test rclpy context/node/executor on that domain, and every process started for the test.
  Waits are for conditions (service available, endpoints matched, message count), never sleeps;
  a started process that dies while we wait fails the wait at once with its log tail.
- :meth:`RosTestEnv.close` always stops every process and shuts the context down (the ``ros``
  fixture calls it also when the test fails), leaving no executor threads and no stray nodes.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

from haql_ros.domain import DomainLease, claim_domain_id

HELPERS = Path(__file__).resolve().parent / "foundation" / "helpers"


class HarnessError(AssertionError):
    """A harness wait failed (timeout or a node process died); the message includes its log."""


class NodeProcess:
    """One node process with its own log file."""

    def __init__(self, argv: Sequence[str], env: Dict[str, str], log_path: Path, name: str) -> None:
        self.argv = list(argv)
        self.name = name
        self.log_path = log_path
        self._log = open(log_path, "wb")
        self.proc = subprocess.Popen(
            self.argv,
            env=env,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
        self.pid = self.proc.pid

    @property
    def returncode(self) -> Optional[int]:
        """Exit code once finished, else None."""
        return self.proc.poll()

    def alive(self) -> bool:
        """True while the process runs."""
        return self.proc.poll() is None

    def log(self, tail: Optional[int] = None) -> str:
        """Output so far (last ``tail`` lines when given)."""
        if not self._log.closed:
            self._log.flush()
        text = self.log_path.read_text(errors="replace")
        return "\n".join(text.splitlines()[-tail:]) if tail else text

    def send_signal(self, sig: int) -> None:
        """Send ``sig`` to the process (no-op when it already ended)."""
        if self.alive():
            self.proc.send_signal(sig)

    def wait(self, timeout: float) -> int:
        """Wait for the process to end; raise :class:`HarnessError` on timeout."""
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise HarnessError(f"{self.name} still running after {timeout:g} s\n{self.log(30)}") from None

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """End the process: ``sig``, then SIGTERM, then SIGKILL of its whole process group."""
        for s, t in ((sig, timeout), (signal.SIGTERM, 5.0)):
            if not self.alive():
                break
            self.proc.send_signal(s)
            try:
                self.proc.wait(timeout=t)
            except subprocess.TimeoutExpired:
                continue
        if self.alive():
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.proc.wait(timeout=10)
        self._log.close()
        return self.proc.returncode


class Collected(list):
    """Messages received by :meth:`RosTestEnv.collect`; ``.subscription`` is the subscription."""

    subscription: Any = None


class RosTestEnv:
    """One isolated ROS domain for a test: an rclpy node in-process plus node processes.

    Args:
        log_dir: where process logs go.
        name: in-test node name.
    """

    def __init__(self, log_dir: Path, name: str = "test_harness") -> None:
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self._lease: Optional[DomainLease] = claim_domain_id()
        self.domain_id = self._lease.domain_id
        self.env = dict(
            os.environ,
            ROS_DOMAIN_ID=str(self.domain_id),
            ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
            PYTHONUNBUFFERED="1",
        )
        self.context = Context()
        from haql_ros.qos import use_dds_profiles

        use_dds_profiles()  # as every node does (haql_ros.node_main)
        rclpy.init(context=self.context, domain_id=self.domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.processes: List[NodeProcess] = []
        self._subscriptions: List[Any] = []

    # -- processes ------------------------------------------------------------------------------
    def start(self, argv: Sequence[str], name: Optional[str] = None) -> NodeProcess:
        """Start any command in this domain."""
        name = name or Path(argv[0]).name
        log = self.log_dir / f"{len(self.processes):02d}_{name}.log"
        proc = NodeProcess(argv, self.env, log, name)
        self.processes.append(proc)
        return proc

    def run(self, package: str, executable: str, *args: str, name: Optional[str] = None) -> NodeProcess:
        """Start ``executable`` of ``package`` as ``ros2 run`` would (through ``haql-ros2-run``)."""
        return self.start(["haql-ros2-run", package, executable, *args], name=name or executable)

    def run_helper(self, script: str, *args: str, name: Optional[str] = None) -> NodeProcess:
        """Start a helper node script from ``tests/foundation/helpers``."""
        return self.start([sys.executable, str(HELPERS / script), *args], name=name or Path(script).stem)

    # -- waits ----------------------------------------------------------------------------------
    def wait_until(
        self, condition: Callable[[], bool], what: str, timeout: float = 20.0, watch: Sequence[NodeProcess] = ()
    ) -> None:
        """Spin the in-test node until ``condition()``; fail on timeout or if a watched process dies."""
        watch = list(watch) or [p for p in self.processes if p.alive()]
        deadline = time.monotonic() + timeout
        while not condition():
            for p in watch:
                if not p.alive():
                    raise HarnessError(
                        f"{p.name} exited with code {p.returncode} while waiting for "
                        f"{what}\n--- {p.name} log ---\n{p.log(40)}"
                    )
            if time.monotonic() > deadline:
                logs = "\n".join(f"--- {p.name} log ---\n{p.log(20)}" for p in self.processes)
                raise HarnessError(f"timed out after {timeout:g} s waiting for {what}\n{logs}")
            self.executor.spin_once(timeout_sec=0.02)

    def wait_for_service(self, srv_type: Any, name: str, timeout: float = 20.0, watch: Sequence[NodeProcess] = ()):
        """Create a client for ``name`` and wait until the service is available; return the client."""
        client = self.node.create_client(srv_type, name)
        self.wait_until(client.service_is_ready, f"service {name}", timeout, watch)
        return client

    def wait_for_subscription_match(
        self, publisher, count: int = 1, timeout: float = 20.0, watch: Sequence[NodeProcess] = ()
    ) -> None:
        """Wait until ``publisher`` (of the in-test node) is matched with ``count`` subscriptions."""
        self.wait_until(
            lambda: publisher.get_subscription_count() >= count,
            f"{count} subscription(s) on {publisher.topic_name}",
            timeout,
            watch,
        )

    def wait_for_publisher_match(
        self, subscription, count: int = 1, timeout: float = 20.0, watch: Sequence[NodeProcess] = ()
    ) -> None:
        """Wait until ``subscription`` (of the in-test node) is matched with ``count`` publishers."""
        self.wait_until(
            lambda: subscription.get_publisher_count() >= count,
            f"{count} publisher(s) on {subscription.topic_name}",
            timeout,
            watch,
        )

    def collect(self, msg_type: Any, topic: str, qos: Any = 10) -> "Collected":
        """Subscribe ``topic`` on the in-test node; return the list that receives every message."""
        received = Collected()
        received.subscription = self.node.create_subscription(msg_type, topic, received.append, qos)
        self._subscriptions.append(received.subscription)
        return received

    # -- teardown -------------------------------------------------------------------------------
    def close(self) -> List[str]:
        """Stop every process (reverse start order), shut the context down; return process logs."""
        logs = []
        for p in reversed(self.processes):
            code = p.stop()
            logs.append(f"--- {p.name} (pid {p.pid}, exit {code}) ---\n{p.log(60)}")
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        if self._lease is not None:
            self._lease.release()
            self._lease = None
        return logs


def stderr_lines(text: str) -> List[str]:
    """Non-empty lines of a process's stderr (pybullet's unconditional build banner left out)."""
    return [s for s in text.splitlines() if s.strip() and not s.startswith("pybullet build time")]


def assert_refused(cases: Sequence[tuple], env: Optional[Dict[str, str]] = None, timeout: float = 60.0) -> None:
    """Start every ``(argv, needle)`` at once; each must end by itself with exit 2, one stderr line, no traceback,
    that line containing ``needle``. (A command that accepted its bad input keeps running and fails here.)"""
    procs = [
        (
            argv,
            needle,
            subprocess.Popen(
                list(argv), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, stdin=subprocess.DEVNULL
            ),
        )
        for argv, needle in cases
    ]
    failures = []
    for argv, needle, p in procs:
        try:
            _, err = p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            p.communicate()
            failures.append(f"{' '.join(argv)}: accepted (still running after {timeout:g} s)")
            continue
        lines = stderr_lines(err)
        if p.returncode != 2 or len(lines) != 1 or "Traceback" in err or needle not in lines[0]:
            failures.append(f"{' '.join(argv)}: exit {p.returncode}, stderr {err[-600:]!r}")
    assert not failures, "\n".join(failures)
