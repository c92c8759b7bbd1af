"""Fast, bounded service calls.

``rclpy.spin_until_future_complete`` costs 13-14 ms per call across processes on this
machine; spinning one persistent executor with ``spin_once`` until the future is done
costs 0.4-0.7 ms (issue 2). Use :class:`ServiceCaller` / :func:`call_service` in every
hot loop.
"""

from __future__ import annotations

import time
from typing import Any, Optional

from rclpy.client import Client
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node


class ServiceTimeout(TimeoutError):
    """A service did not answer (or did not appear) within the timeout."""


def call_service(client: Client, request: Any, executor: Executor, timeout_sec: float = 10.0) -> Any:
    """Call a service and wait for its response by spinning ``executor`` with ``spin_once``.

    Args:
        client: the service client (its node must be added to ``executor``).
        request: the request message.
        executor: executor that spins the client's node, not spun in another thread; or the
            :class:`haql_ros.graph.ThreadWaiter` of this thread when another thread spins it.
        timeout_sec: maximum wait for the response, seconds.

    Returns:
        The response message.

    Raises:
        ServiceTimeout: no response within ``timeout_sec`` (the pending request is dropped).
    """
    future = client.call_async(request)
    notify = getattr(executor, "notify", None)  # a haql_ros.graph.ThreadWaiter: woken when the answer comes
    if notify is not None:
        future.add_done_callback(notify)
    deadline = time.monotonic() + timeout_sec
    while not future.done():
        remaining = deadline - time.monotonic()
        if remaining <= 0.0:
            client.remove_pending_request(future)
            raise ServiceTimeout(f"service {client.srv_name} did not answer within {timeout_sec:g} s")
        executor.spin_once(timeout_sec=min(remaining, 0.5))
    exc = future.exception()
    if exc is not None:
        raise exc
    return future.result()


def wait_for_service(client: Client, executor: Executor, timeout_sec: float = 10.0) -> None:
    """Wait until the client's service is available, spinning ``executor`` meanwhile.

    Raises:
        ServiceTimeout: the service did not appear within ``timeout_sec``.
    """
    deadline = time.monotonic() + timeout_sec
    while not client.service_is_ready():
        remaining = deadline - time.monotonic()
        if remaining <= 0.0:
            raise ServiceTimeout(f"service {client.srv_name} not available after {timeout_sec:g} s")
        # wait_for_service sleeps on graph events; short slices keep the executor responsive.
        client.wait_for_service(timeout_sec=min(remaining, 0.05))
        if not hasattr(executor, "notify"):  # a ThreadWaiter: another thread spins
            executor.spin_once(timeout_sec=0.0)


class ServiceCaller:
    """A client plus the executor that spins it: ``caller(request)`` returns the response.

    Args:
        node: node that owns the client.
        srv_type: service type class, e.g. ``haql_msgs.srv.ExecuteAction``.
        name: service name.
        executor: executor spinning ``node``; a private ``SingleThreadedExecutor`` holding
            ``node`` is created when None (then ``node`` must not be spun elsewhere).
        timeout_sec: default per-call timeout, seconds.
    """

    def __init__(
        self,
        node: Node,
        srv_type: Any,
        name: str,
        executor: Optional[Executor] = None,
        timeout_sec: float = 10.0,
    ) -> None:
        self.node = node
        self.client = node.create_client(srv_type, name)
        self.srv_type = srv_type
        if executor is None:
            executor = SingleThreadedExecutor(context=node.context)
            executor.add_node(node)
        self.executor = executor
        self.timeout_sec = timeout_sec

    def wait_ready(self, timeout_sec: Optional[float] = None) -> None:
        """Block until the service is available (see :func:`wait_for_service`)."""
        wait_for_service(self.client, self.executor, self.timeout_sec if timeout_sec is None else timeout_sec)

    def __call__(self, request: Any = None, timeout_sec: Optional[float] = None) -> Any:
        """Call the service (default request when None) and return the response."""
        if request is None:
            request = self.srv_type.Request()
        return call_service(
            self.client, request, self.executor, self.timeout_sec if timeout_sec is None else timeout_sec
        )
