"""Readiness waits on the ROS graph: never sleep, wait for a specific condition with a timeout.

A publisher that already sees a subscription can still lose its first messages (issue 2):
wait until :func:`wait_for_subscribers` says the match is complete, or use
:data:`haql_ros.qos.LATCHED` where a late joiner needs the data.
"""

from __future__ import annotations

import time
from typing import Callable

from rclpy.executors import Executor
from rclpy.publisher import Publisher
from rclpy.subscription import Subscription


class GraphTimeout(TimeoutError):
    """A graph condition (matched endpoints, topic, service) did not hold within the timeout."""


def wait_until(
    condition: Callable[[], bool], executor: Executor, timeout_sec: float, what: str, slice_sec: float = 0.02
) -> None:
    """Spin ``executor`` in short slices until ``condition()`` is true.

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
