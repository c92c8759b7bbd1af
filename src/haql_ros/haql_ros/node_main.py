"""The one ``main()`` pattern for every HAQL node (as in ros2/examples, jazzy).

Example::

    def main(args=None):
        return run_node(SimulatorNode, args=args)

``run_node`` initializes rclpy, builds the node, spins it, and always destroys the node
and shuts rclpy down. Ctrl-C (SIGINT), SIGTERM and ``ExternalShutdownException`` end the
node cleanly with exit code 0; a :class:`FatalError` (or any exception while building the
node) prints one line ``<node>: error: <message>`` and returns exit code 1 (2 for a
:class:`UsageError`, i.e. a user mistake such as a bad parameter). Any other exception also
gives one line and exit code 1; set ``HAQL_TRACEBACK=1`` to get the traceback as well.
Malformed ``--ros-args`` (``-p seed``, ``--ros-args --bogus``) or arguments that are not ROS arguments are
refused before the node is built: one line, exit code 2. With ``HAQL_PARENT_PID`` set (``haql-launch`` sets it)
the node shuts down cleanly when that process is gone.
"""

from __future__ import annotations

import os
import signal
import sys
import traceback
from typing import Callable, Optional, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from .qos import use_dds_profiles


class FatalError(RuntimeError):
    """A node cannot continue; ``run_node`` prints the message in one line and exits 1."""


class UsageError(FatalError):
    """A user mistake (bad parameter, missing file); ``run_node`` exits 2."""


def _install_polite_signal_handlers() -> None:
    """Make the first SIGINT/SIGTERM only shut rclpy down, never raise inside a callback.

    rclpy's signal handler shuts the context down (the executor then leaves ``spin`` with
    ``ExternalShutdownException`` between callbacks) and chains to the Python handler it found;
    Python's default SIGINT handler would raise ``KeyboardInterrupt`` at an arbitrary bytecode,
    e.g. half-way through writing a record. So the handler installed here ignores the first
    signal (rclpy's shutdown ends the node) and raises ``KeyboardInterrupt`` only on a second one
    more than 2 s later, as an escape hatch from a callback that never returns. (A node whose launcher dies
    gets SIGTERM from the kernel and from its parent watch at about the same time: that must not cut the
    recorder's close short.)
    """
    import time

    seen: list = []

    def handler(signum, frame):  # noqa: ARG001 - signal handler signature
        now = time.monotonic()
        seen.append(now)
        if now - seen[0] > 2.0:
            raise KeyboardInterrupt

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, handler)


def _check_arguments(argv: list) -> str:
    """'' when rclpy accepts ``argv`` and nothing but ROS arguments follows the program name, else the problem."""
    from rclpy.context import Context
    from rclpy.utilities import remove_ros_args

    probe = Context()
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 2)  # rcl logs its own "Failed to parse global arguments" line: the message below says it
    try:
        probe.init(args=argv)
    except Exception as exc:  # noqa: BLE001 - rcl reports malformed --ros-args as several exception types
        text = " ".join(str(exc).split()).replace("failed to initialize rcl: ", "") or type(exc).__name__
        if type(exc).__name__ == "UnknownROSArgsError":
            text = "unknown ROS argument(s) " + text.strip("[]").replace("'", "")
        text = text.split(", at /")[0].split(". Error:")[0]
        return f"malformed --ros-args ({text[:200]}); expected --ros-args -p NAME:=VALUE ..."
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)
        probe.try_shutdown()
    extra = remove_ros_args(argv)[1:]
    if extra:
        return f"unexpected argument(s) {' '.join(extra)}; parameters go after --ros-args as -p NAME:=VALUE"
    return ""


def _watch_parent() -> None:
    """With ``HAQL_PARENT_PID`` set (the launcher sets it), end this node when that process is gone.

    The launcher also asks the kernel for SIGTERM on its death (``prctl(PR_SET_PDEATHSIG)``); this thread
    covers processes started through a wrapper. The node gets SIGTERM, i.e. the normal clean shutdown (the
    recorder closes its bag).
    """
    import threading
    import time

    try:
        parent = int(os.environ.get("HAQL_PARENT_PID", "0"))
    except ValueError:
        return
    if parent <= 0:
        return

    direct = os.getppid() == parent

    def gone() -> bool:
        if direct:
            return os.getppid() != parent  # reparented: the parent died (even if not reaped yet)
        try:
            os.kill(parent, 0)
        except ProcessLookupError:
            return True
        except PermissionError:
            pass
        return False

    def watch() -> None:
        while not gone():
            time.sleep(0.25)
        time.sleep(0.5)  # the kernel's PR_SET_PDEATHSIG signal, if any, comes first
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=watch, name="haql-parent-watch", daemon=True).start()


def run_node(
    node_factory: Callable[[], Node],
    args: Optional[Sequence[str]] = None,
    name: Optional[str] = None,
    loop: bool = False,
) -> int:
    """Init rclpy, create the node, spin until shutdown (or run its loop), clean up; return the exit code.

    Args:
        node_factory: builds the node (called after ``rclpy.init``).
        args: command line (``sys.argv`` when None); ROS arguments are handled by rclpy.
        name: name used in error messages (defaults to the factory's name).
        loop: the node drives its own loop: call ``node.run()`` (which spins its executor itself) instead of
            spinning, and end when it returns. Ctrl-C then raises ``KeyboardInterrupt`` in the loop at once
            (rclpy's polite first-signal handling would leave a loop waiting for messages that never come).

    Returns:
        0 on a clean shutdown (Ctrl-C, SIGTERM, external shutdown), 1 on a fatal error,
        2 on a usage error.
    """
    label = name or getattr(node_factory, "__name__", "node")
    if not loop:
        _install_polite_signal_handlers()
    argv = list(sys.argv if args is None else args)
    problem = _check_arguments(argv)
    if problem:
        print(f"{label}: error: {problem}", file=sys.stderr, flush=True)
        return 2
    use_dds_profiles()
    rclpy.init(args=argv)
    _watch_parent()
    node = None
    code = 0
    try:
        node = node_factory()
        if loop:
            node.run()
        else:
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    except UsageError as exc:
        print(f"{label}: error: {exc}", file=sys.stderr, flush=True)
        code = 2
    except FatalError as exc:
        print(f"{label}: error: {exc}", file=sys.stderr, flush=True)
        code = 1
    except Exception as exc:  # noqa: BLE001
        if not rclpy.ok():
            # A signal shut the context down while the executor was between waits (e.g. building
            # its wait set): rcl reports an invalid context. That is a normal shutdown.
            code = 0
        else:
            print(f"{label}: error: {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
            if os.environ.get("HAQL_TRACEBACK"):
                traceback.print_exc()
            code = 1
    finally:
        if node is not None:
            on_shutdown = getattr(node, "on_shutdown", None)
            if callable(on_shutdown):
                try:
                    on_shutdown()
                except Exception as exc:  # noqa: BLE001 - report, still clean up
                    print(f"{label}: error during shutdown: {exc}", file=sys.stderr, flush=True)
                    code = code or 1
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def main_wrapper(
    node_factory: Callable[[], Node], name: Optional[str] = None, loop: bool = False
) -> Callable[..., int]:
    """Return a console-script ``main(args=None)`` that exits with ``run_node``'s code."""

    def main(args: Optional[Sequence[str]] = None) -> int:
        sys.exit(run_node(node_factory, args=args, name=name, loop=loop))

    return main
