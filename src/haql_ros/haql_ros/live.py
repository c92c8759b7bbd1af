"""Live view node: ``ros2 run haql_ros live`` serves the graph's topics to the Foxglove app over WebSocket.

Open Foxglove, "Open connection", "Foxglove WebSocket", ``ws://localhost:8765`` (and the layout
``docs/foxglove/haql_layout.json``). The node speaks the Foxglove WebSocket protocol
(``foxglove.websocket.v1``) through ``foxglove-sdk``: every topic discovered on the graph (or the
``topics`` parameter) becomes a channel with message encoding ``cdr`` and the type's complete ``ros2msg``
schema (:func:`haql_ros.msgdefs.full_definition`, the text ``ros2 bag record`` writes), and each message is
passed on as the CDR bytes DDS delivered (raw subscriptions, never deserialized or re-serialized), with its
DDS receive time as log time.

It stays out of the lockstep loop: as foxglove_bridge, it subscribes to a ROS topic only while a client is
subscribed to its channel (no client, no ROS subscription: the graph publishes exactly as without the node);
the subscriptions belong to an inner node that no executor spins, and a timer takes every queued message of
every topic each ``batch_period`` s (one wake-up per batch, however fast the graph runs). A subscription to a
latched topic (transient local: ``map``, ``heuristic``, ``/tf_static``) gets its last message from DDS.

Parameters (read-only, :func:`haql_ros.params.declare_config`): ``port`` (8765; 0 = any free port, printed),
``host`` (127.0.0.1), ``topics`` (empty = every topic), ``exclude`` (regex, full match), ``topic_timeout``
(s a named topic may take to appear), ``batch_period``, ``discovery_period``, ``qos_depth``.
Errors, one line and exit code 2: the port is taken, a malformed or unknown topic name (a ``topics`` entry
nobody publishes within ``topic_timeout``), a bad regex. The graph is never affected.
"""

from __future__ import annotations

import re
import sys
import time
from collections import deque
from typing import Dict, List

import rclpy
from haql_core.params import Param
from rclpy.clock import Clock, ClockType

from haql_ros.intake import take_queued
from haql_ros.msgdefs import DefinitionNotFound, full_definition
from haql_ros.node_main import UsageError, main_wrapper
from haql_ros.params import ConfigNode, declare_config
from haql_ros.qos import adapt_request_to_offers
from haql_ros.recorder import import_message_type, is_hidden

__all__ = ["DEFAULT_PORT", "LiveView", "live_parameters", "main"]

DEFAULT_PORT = 8765
"""The Foxglove WebSocket port (the Foxglove app's default connection ``ws://localhost:8765``)."""


def live_parameters() -> dict:
    """The live node's parameters (see the module docstring)."""
    return {
        "port": Param(DEFAULT_PORT, "TCP port of the Foxglove WebSocket server (0 = any free port)", 0, 65535),
        "host": Param("127.0.0.1", "address to listen on (localhost only by default)"),
        "topics": Param([""], "topics to serve; empty = every discovered topic"),
        "exclude": Param("", "regex (full match) of topic names not to serve in all-topics mode"),
        "topic_timeout": Param(
            10.0, "s a topic named in `topics` may take to appear before it is refused", 0.0, 3600.0, lo_open=True
        ),
        "batch_period": Param(0.02, "s between passes that take every queued message", 0.001, 1.0),
        "discovery_period": Param(0.5, "s between graph scans for new topics", 0.01, 60.0),
        "qos_depth": Param(100, "subscription queue depth per topic", 1, 100_000),
    }


def _listener_class():
    from foxglove.websocket import ServerListener

    class Listener(ServerListener):
        """Queue the clients' (un)subscriptions; the node's timer acts on them (foxglove calls from its thread)."""

        def __init__(self) -> None:
            self.events: deque = deque()

        def on_subscribe(self, client, channel) -> None:  # noqa: ARG002 - foxglove's signature
            self.events.append((str(channel.topic), +1))

        def on_unsubscribe(self, client, channel) -> None:  # noqa: ARG002
            self.events.append((str(channel.topic), -1))

    return Listener


class LiveView(ConfigNode):
    """Serve every graph topic, raw CDR with its ros2msg schema, over the Foxglove WebSocket protocol."""

    def __init__(self) -> None:
        super().__init__("live")
        p = declare_config(self, live_parameters(), readme="src/haql_ros/haql_ros/live.py")
        from rclpy.validate_full_topic_name import validate_full_topic_name
        from rclpy.exceptions import InvalidTopicNameException

        self.wanted: List[str] = []
        for t in (x for x in p["topics"] or [] if x):
            name = t if t.startswith("/") else "/" + t
            try:
                validate_full_topic_name(name)
            except InvalidTopicNameException:
                raise UsageError(f"parameter topics: {t!r} is not a valid topic name") from None
            self.wanted.append(name)
        try:
            self.exclude = re.compile(p["exclude"]) if p["exclude"] else None
        except re.error as exc:
            raise UsageError(f"parameter exclude: invalid regex ({exc})") from None
        self.qos_depth = int(p["qos_depth"])
        self.topic_timeout = float(p["topic_timeout"])
        import foxglove

        self._fg = foxglove
        self.fg_context = foxglove.Context()
        self.listener = _listener_class()()
        host, port = str(p["host"]), int(p["port"])
        try:
            self.server = foxglove.start_server(
                name="haql",
                host=host,
                port=port,
                context=self.fg_context,
                server_listener=self.listener,
                supported_encodings=["cdr"],
            )
        except RuntimeError as exc:
            why = str(exc).split(": ", 1)[-1]
            raise UsageError(
                f"parameter port: cannot serve on {host}:{port} ({why}); another live view or "
                "Foxglove bridge may hold it: choose another port (-p port:=N, haql-launch "
                "--live-port N)"
            ) from None
        self.port = int(self.server.port)
        self.intake = rclpy.create_node(
            f"{self.get_name()}_intake", context=self.context, start_parameter_services=False
        )
        self.channels: Dict[str, object] = {}
        self.types: Dict[str, tuple] = {}  # topic -> (message class, subscription QoS)
        self.subs: Dict[str, object] = {}
        self.client_count: Dict[str, int] = {}  # topic -> subscribed clients
        self._skipped: Dict[str, str] = {}
        self._t0 = time.monotonic()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(float(p["discovery_period"]), self._scan, clock=steady)
        self.create_timer(float(p["batch_period"]), self._forward, clock=steady)
        print(
            f"live: Foxglove WebSocket server on ws://{host}:{self.port} "
            f"({'topics ' + ', '.join(self.wanted) if self.wanted else 'every topic'})",
            flush=True,
        )
        self._scan()

    # -- discovery ------------------------------------------------------------------------------
    def _scan(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self.channels or topic in self._skipped:
                continue
            if self.wanted:
                if topic not in self.wanted:
                    continue
            elif is_hidden(topic) or (self.exclude is not None and self.exclude.fullmatch(topic)):
                continue
            publishers = [e for e in self.get_publishers_info_by_topic(topic) if e.node_name != self.intake.get_name()]
            if publishers:
                self._serve(topic, types[0], publishers)
        missing = [t for t in self.wanted if t not in self.channels and t not in self._skipped]
        if missing and time.monotonic() - self._t0 > self.topic_timeout:
            known = sorted(t for t, _ in self.get_topic_names_and_types())
            raise UsageError(
                f"parameter topics: no such topic on the graph after {self.topic_timeout:g} s: "
                f"{', '.join(missing)} (topics: {', '.join(known) or 'none'})"
            )

    def _serve(self, topic: str, type_name: str, publishers) -> None:
        try:
            msg_type = import_message_type(type_name)
            encoding, text = full_definition(type_name)
        except (ImportError, AttributeError, ValueError, DefinitionNotFound) as exc:
            self._skipped[topic] = str(exc)
            print(f"live: not serving {topic} [{type_name}]: {exc}", flush=True)
            return
        schema = self._fg.Schema(name=type_name, encoding=encoding, data=text.encode())
        self.channels[topic] = self._fg.Channel(topic, schema=schema, message_encoding="cdr", context=self.fg_context)
        offered = [e.qos_profile for e in publishers]
        self.types[topic] = (msg_type, adapt_request_to_offers(offered, depth=self.qos_depth))
        print(f"live: serving {topic} [{type_name}]", flush=True)  # stdout: stderr is for the one error line

    # -- forwarding -----------------------------------------------------------------------------
    def _follow_clients(self) -> None:
        """Create the ROS subscription of a channel at its first client, destroy it after its last."""
        while self.listener.events:
            topic, delta = self.listener.events.popleft()
            if topic not in self.types:
                continue
            n = self.client_count.get(topic, 0) + delta
            self.client_count[topic] = max(n, 0)
            if n > 0 and topic not in self.subs:
                msg_type, qos = self.types[topic]
                self.subs[topic] = self.intake.create_subscription(msg_type, topic, lambda _m: None, qos, raw=True)
            elif n <= 0 and topic in self.subs:
                self.intake.destroy_subscription(self.subs.pop(topic))

    def _forward(self) -> None:
        self._follow_clients()
        for topic, sub in self.subs.items():
            taken = take_queued(sub, self.qos_depth, raw=True)
            if not taken:
                continue
            channel = self.channels[topic]
            for data, info in taken:
                t = int(info.get("received_timestamp", 0) or 0) or time.time_ns()
                channel.log(data, log_time=t)

    def on_shutdown(self) -> None:
        """Stop the server, close the channels (called by haql_ros.node_main.run_node)."""
        for ch in self.channels.values():
            ch.close()
        self.server.stop()
        self.intake.destroy_node()


main = main_wrapper(LiveView, name="live")


if __name__ == "__main__":
    sys.exit(main())
