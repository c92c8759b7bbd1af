"""Readiness waits on the ROS graph: never sleep, wait for a specific condition with a timeout.

A publisher that already sees a subscription can still lose its first messages (issue 2):
wait until :func:`wait_for_subscribers` says the match is complete, or use
:data:`haql_ros.qos.LATCHED` where a late joiner needs the data.
"""

from __future__ import annotations

import threading
import time
from typing import Callable

from rclpy.executors import Executor
from rclpy.publisher import Publisher
from rclpy.subscription import Subscription


class GraphTimeout(TimeoutError):
    """A graph condition (matched endpoints, topic, service) did not hold within the timeout."""


class WaitCancelled(RuntimeError):
    """A :class:`ThreadWaiter` was cancelled (the run is stopping) while a thread waited on it."""


class ThreadWaiter:
    """Stands in for the executor in the waits of one thread while another thread spins the executor.

    Every wait of this module and of :mod:`haql_ros.service` calls ``executor.spin_once(timeout_sec)`` until its
    condition holds; given a ThreadWaiter instead, the waiting thread sleeps until a callback of the spinning
    thread calls :meth:`notify` (or the slice ends). A notification that comes before the wait is kept, so none
    is lost between a condition check and the sleep. :meth:`cancel` makes every later wait raise
    :class:`WaitCancelled`.
    """

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._pending = False
        self._cancelled = ""

    def notify(self, *_args) -> None:
        """Wake the waiting thread (usable as a callback: arguments are ignored)."""
        with self._cond:
            self._pending = True
            self._cond.notify_all()

    def cancel(self, why: str = "cancelled") -> None:
        """Make the waiting thread stop at its next wait."""
        with self._cond:
            self._cancelled = why
            self._cond.notify_all()

    def spin_once(self, timeout_sec: float | None = None) -> None:
        """Sleep until :meth:`notify` (or ``timeout_sec``); raise :class:`WaitCancelled` after :meth:`cancel`."""
        with self._cond:
            if not self._pending and not self._cancelled:
                self._cond.wait(timeout_sec)
            self._pending = False
            if self._cancelled:
                raise WaitCancelled(self._cancelled)


def wait_until(
    condition: Callable[[], bool], executor: Executor, timeout_sec: float, what: str, slice_sec: float = 0.02
) -> None:
    """Spin ``executor`` (or sleep on a :class:`ThreadWaiter`) in short slices until ``condition()`` is true.

    Raises:
        GraphTimeout: naming ``what`` when ``timeout_sec`` passes first.
    """
    deadline = time.monotonic() + timeout_sec
    while not condition():
        remaining = deadline - time.monotonic()
        if remaining <= 0.0:
            raise GraphTimeout(f"timed out after {timeout_sec:g} s waiting for {what}")
        executor.spin_once(timeout_sec=min(remaining, slice_sec))


def wait_for_subscribers(publisher: Publisher, executor: Executor, count: int = 1, timeout_sec: float = 10.0) -> None:
    """Wait until ``publisher`` is matched with at least ``count`` subscriptions."""
    wait_until(
        lambda: publisher.get_subscription_count() >= count,
        executor,
        timeout_sec,
        f"{count} subscription(s) on {publisher.topic_name}",
    )


def wait_for_publishers(
    subscription: Subscription, executor: Executor, count: int = 1, timeout_sec: float = 10.0
) -> None:
    """Wait until ``subscription`` is matched with at least ``count`` publishers."""
    wait_until(
        lambda: subscription.get_publisher_count() >= count,
        executor,
        timeout_sec,
        f"{count} publisher(s) on {subscription.topic_name}",
    )
