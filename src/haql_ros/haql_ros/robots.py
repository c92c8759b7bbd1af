"""Multi-robot nodes: one process hosts many robots under namespaces, as Stage and Gazebo do.

A node started with ``host_robots:=true`` hosts no robot at first and offers two private services (haql_msgs;
``/simulator/add_robot`` for the node ``simulator``):

* ``~/add_robot`` (``AddRobot``: name, seed): one more robot whose topics, services and TF frames live under the
  namespace ``name`` (``haql/s07/odom``, ``haql/s07/execute_action``, frame ``haql/s07/base_link``); it behaves
  as the same node started alone in that namespace with ``seed:=seed``;
* ``~/remove_robot`` (``RemoveRobot``: name): its publishers wait until every reliable subscriber acknowledged
  their last messages, then its entities are destroyed (so a node's wait set holds only live robots: rclpy
  rebuilds it on every wake-up, at a cost that grows with the number of entities).

With default parameters a node hosts exactly one robot in its own namespace (name ``""``), as before:
``ros2 run haql_sim simulator`` is unchanged. The per-robot pieces of a node are a :class:`RobotPort`;
:func:`offer_when_matched` offers a robot's services only once its publishers have their subscribers (the
recorder), so nothing a robot publishes can be missed by a recorder started with the graph.
"""

from __future__ import annotations

import time
from typing import Callable, Dict

from haql_core.params import Param
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.validate_namespace import validate_namespace

__all__ = [
    "HOST_PARAMETERS",
    "MainThreadCalls",
    "RobotHost",
    "RobotPort",
    "frame",
    "offer_when_matched",
    "robot_name_problem",
]

HOST_PARAMETERS = {
    "host_robots": Param(
        False,
        "multi-robot mode: start with no robot and offer add_robot / remove_robot (haql_msgs), each robot under "
        "its own namespace (haql_ros.robots); false = one robot in the node's namespace",
    ),
    "wait_for_subscribers": Param(
        0,
        "offer a robot's services only once each of its publishers (and the node's /tf) has this many subscribers "
        "(at most 10 s; the launcher sets 1, the recorder), so a recorder started with the graph misses nothing",
        0,
        1000,
    ),
}

SUBSCRIBER_WAIT = 10.0
"""Seconds a robot waits for ``wait_for_subscribers`` before offering its services anyway (with a warning)."""


def robot_name_problem(name: str) -> str:
    """'' if ``name`` is a valid relative robot namespace (``haql/s07``), else what is wrong with it."""
    if not name:
        return "a robot name must not be empty"
    if name.startswith("/") or name.endswith("/"):
        return f"robot name {name!r} must be relative, without a leading or trailing '/'"
    try:
        validate_namespace("/" + name)
    except Exception as exc:  # noqa: BLE001 - rclpy raises InvalidNamespaceException with the reason
        return f"robot name {name!r} is not a valid ROS namespace ({str(exc).splitlines()[0]})"
    return ""


def frame(prefix: str, name: str) -> str:
    """TF frame ``name`` of a robot (``haql/s07/base_link``; the bare name for the node's own robot)."""
    return prefix + name


class RobotPort:
    """The entities of one robot in a node: names under its namespace, destroyed together by :meth:`close`."""

    def __init__(self, node, name: str):
        self.node = node
        self.name = name
        self.prefix = f"{name}/" if name else ""
        self._publishers: list = []
        self._entities: list = []  # (destroy function, entity)
        self.offered = False

    def topic(self, relative: str) -> str:
        """A topic or service name of this robot."""
        return self.prefix + relative

    def publisher(self, msg_type, relative: str, qos):
        """A publisher of this robot's topic ``relative``."""
        pub = self.node.create_publisher(msg_type, self.topic(relative), qos)
        self._publishers.append(pub)
        self._entities.append((self.node.destroy_publisher, pub))
        return pub

    def subscription(self, msg_type, relative: str, callback, qos, **kwargs):
        """A subscription to this robot's topic ``relative``."""
        sub = self.node.create_subscription(msg_type, self.topic(relative), callback, qos, **kwargs)
        self._entities.append((self.node.destroy_subscription, sub))
        return sub

    def caller(self, srv_type, relative: str, executor, timeout: float):
        """A :class:`haql_ros.service.ServiceCaller` of this robot's service ``relative``."""
        from haql_ros.service import ServiceCaller

        caller = ServiceCaller(self.node, srv_type, self.topic(relative), executor, timeout)
        self._entities.append((self.node.destroy_client, caller.client))
        return caller

    def service(self, srv_type, relative: str, callback):
        """This robot's service ``relative``."""
        srv = self.node.create_service(srv_type, self.topic(relative), callback)
        self._entities.append((self.node.destroy_service, srv))
        return srv

    @property
    def publishers(self) -> list:
        """The robot's publishers."""
        return list(self._publishers)

    def wait_acknowledged(self, timeout: float = 5.0) -> None:
        """Wait (up to ``timeout`` s in all) until every reliable subscriber acknowledged every message published."""
        deadline = time.monotonic() + timeout
        for pub in self._publishers:
            remaining = max(0.0, deadline - time.monotonic())
            try:
                pub.wait_for_all_acked(Duration(seconds=remaining))
            except Exception:  # noqa: BLE001 - best effort publishers have nothing to acknowledge
                pass

    def destroy(self) -> None:
        """Destroy every entity (from the thread that spins the node: rclpy's executor must not be waiting on them)."""
        for destroy, entity in reversed(self._entities):
            destroy(entity)
        self._entities.clear()
        self._publishers.clear()

    def close(self, ack_timeout: float = 5.0) -> None:
        """:meth:`wait_acknowledged`, then :meth:`destroy`."""
        self.wait_acknowledged(ack_timeout)
        self.destroy()


class MainThreadCalls:
    """Run functions in the thread that spins a node, on request of other threads (rclpy is not thread-safe there).

    Creating or destroying entities while the executor builds or waits on its wait set fails with
    ``InvalidHandle`` (seen with many sessions in one learner); a guard condition wakes the executor, whose
    thread then runs the queued calls between two waits.
    """

    def __init__(self, node):
        import queue
        import threading

        self._queue: "queue.SimpleQueue" = queue.SimpleQueue()
        self._main = threading.get_ident()
        self._guard = node.create_guard_condition(self._drain)

    def _drain(self) -> None:
        import queue

        while True:
            try:
                fn, box, done = self._queue.get_nowait()
            except queue.Empty:
                return
            try:
                box.append((True, fn()))
            except BaseException as exc:  # noqa: BLE001 - handed back to the calling thread
                box.append((False, exc))
            done.set()

    def __call__(self, fn, timeout: float = 60.0):
        """``fn()`` in the spinning thread (at once when called from it); its result, or its exception raised."""
        import threading

        if threading.get_ident() == self._main:
            return fn()
        box: list = []
        done = threading.Event()
        self._queue.put((fn, box, done))
        self._guard.trigger()
        if not done.wait(timeout):
            raise TimeoutError(f"the node's spinning thread did not run a call within {timeout:g} s")
        ok, value = box[0]
        if not ok:
            raise value
        return value


def offer_when_matched(node, port: RobotPort, count: int, offer: Callable[[], None], also=()) -> None:
    """Call ``offer()`` once each publisher of ``port`` and of ``also`` (the node's ``/tf``) has ``count`` subscribers.

    With ``count`` 0 at once.

    A steady-clock timer checks (nothing sleeps; with ``use_sim_time`` the ROS clock stands still until the
    first action); after :data:`SUBSCRIBER_WAIT` seconds it offers anyway, with a warning.
    """
    if count <= 0:
        offer()
        port.offered = True
        return
    offer_by = time.monotonic() + SUBSCRIBER_WAIT
    holder: list = []

    def check() -> None:
        if port.offered:
            return
        ready = all(p.get_subscription_count() >= count for p in (*port.publishers, *also))
        if not ready and time.monotonic() < offer_by:
            return
        if not ready:
            node.get_logger().warning(
                f"robot {port.name or '(root)'}: offering services with fewer than {count} subscribers on its "
                f"topics after {SUBSCRIBER_WAIT:g} s"
            )
        node.destroy_timer(holder[0])
        port.offered = True
        offer()

    steady = Clock(clock_type=ClockType.STEADY_TIME)
    holder.append(node.create_timer(0.01, check, clock=steady))
    port._entities.append((node.destroy_timer, holder[0]))  # a robot removed before it was offered: no timer left


class RobotHost:
    """``add_robot`` / ``remove_robot`` for a node whose robots are built by ``make_robot(name, seed)``.

    ``make_robot`` returns an object with ``close()`` (usually holding a :class:`RobotPort`) or raises
    ``ValueError`` with a one-line reason; the services answer ``success=false`` with it.
    """

    def __init__(self, node, make_robot: Callable[[str, int], object]):
        from haql_msgs.srv import AddRobot, RemoveRobot

        self.node = node
        self.make_robot = make_robot
        self.robots: Dict[str, object] = {}
        node.create_service(AddRobot, "~/add_robot", self._on_add)
        node.create_service(RemoveRobot, "~/remove_robot", self._on_remove)

    def _on_add(self, request, response):
        name = str(request.name)
        problem = robot_name_problem(name) or (f"robot {name!r} exists already" if name in self.robots else "")
        if not problem:
            try:
                self.robots[name] = self.make_robot(name, int(request.seed))
            except ValueError as exc:
                problem = f"robot {name!r}: {exc}"
        response.success = not problem
        response.message = problem or f"robot {name} added"
        if problem:
            self.node.get_logger().error(f"add_robot: {problem}")
        return response

    def _on_remove(self, request, response):
        robot = self.robots.pop(str(request.name), None)
        if robot is None:
            response.success, response.message = False, f"no robot {request.name!r}"
            return response
        robot.close()
        response.success, response.message = True, f"robot {request.name} removed"
        return response
