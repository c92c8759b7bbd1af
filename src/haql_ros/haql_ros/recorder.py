"""MCAP recorder node: ``ros2 run haql_ros recorder --ros-args -p output:=bags/run.mcap``.

Records topics as raw CDR (``raw=True`` subscriptions: bytes pass through without
deserialization) into a ROS 2 profile MCAP file laid out as rosbag2 writes it (see
:mod:`haql_ros.mcap_writer`). Topics are the ``topics`` parameter, or every topic discovered
on the graph when it is empty (hidden topics and the ``exclude`` regex left out). Each topic's
subscription QoS is adapted to its publishers (rosbag2's rule: reliable / transient local only
if every publisher offers it) and the publishers' QoS goes to ``offered_qos_profiles``.

Ctrl-C or SIGTERM end it with a complete file (summary, index, ``rosbag2`` metadata); after a
SIGKILL every finished chunk is on disk (``flush_period`` bounds the loss) and
``haql-bag-recover`` rebuilds a complete file.

Never overwrites: an existing ``output`` is refused (one line, exit 2) unless ``overwrite``; the bag is
written as ``<output>.<pid>.part`` and renamed to ``output`` when it closes cleanly (see
:mod:`haql_ros.mcap_writer`), so a crash leaves only the ``.part`` file, which ``haql-bag-recover`` completes.

Parameters (all read-only, checked by :func:`haql_ros.params.declare_config`):
    output (str): file to write; default ``$HAQL_BAG_DIR`` (or ``bags``) ``/recording_<UTC time>.mcap``.
    overwrite (bool): replace an existing ``output`` (default false: refuse it).
    topics (str[]): topics to record; empty = all discovered topics.
    exclude (str): regex (full match) of topic names not to record in all-topics mode.
    chunk_size (int): uncompressed bytes per chunk (default 786432, as rosbag2).
    compression (str): ``zstd`` (default), ``lz4`` or ``none``.
    flush_period (float): seconds after which the open chunk is written even if not full;
        0 disables (default 1.0).
    discovery_period (float): seconds between graph scans for new topics (default 0.1).
    qos_depth (int): subscription queue depth (default 1000).
    batch_period (float): s; after a message wakes the recorder it waits this long, then takes every
        queued message of every topic in one pass and writes them sorted by receive time (default 0.01;
        0 = one wake-up per message). Batching cuts the recorder's CPU per message several-fold;
        ``log_time`` stays the DDS receive time (system clock), so the delay does not show in the bag.
"""

from __future__ import annotations

import importlib
import os
import re
import sys
import time
from pathlib import Path
from typing import Dict, List, Optional, Tuple

from haql_core.cli_errors import os_error_message
from haql_core.params import Param
from rclpy.clock import Clock, ClockType

from haql_ros.intake import take_queued
from haql_ros.mcap_writer import DEFAULT_CHUNK_SIZE, Ros2McapWriter, TopicRecord
from haql_ros.msgdefs import DefinitionNotFound
from haql_ros.node_main import UsageError, run_node
from haql_ros.params import ConfigNode, declare_config
from haql_ros.qos import adapt_request_to_offers, qos_profiles_to_yaml


def import_message_type(type_name: str):
    """Import the Python class of ``pkg/msg/Type``."""
    pkg, ns, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{ns}"), name)


def type_hash_string(type_hash) -> str:
    """``RIHS01_<hex>`` as rosidl_stringify_type_hash, empty for an unset hash."""
    if type_hash is None or getattr(type_hash, "version", -1) < 0:
        return ""
    return f"RIHS{type_hash.version:02d}_{bytes(type_hash.value).hex()}"


def is_hidden(topic: str) -> bool:
    """True for hidden topics (a name token starting with ``_``), skipped like rosbag2 does."""
    return any(part.startswith("_") for part in topic.split("/") if part)


def recorder_parameters() -> Dict[str, Param]:
    """The recorder's parameters (see the module docstring)."""
    default_out = str(
        Path(os.environ.get("HAQL_BAG_DIR", "bags")) / time.strftime("recording_%Y%m%d_%H%M%S.mcap", time.gmtime())
    )
    return {
        "output": Param(default_out, "MCAP file to write (refused if it exists, unless overwrite)"),
        "overwrite": Param(False, "replace an existing output when the recording closes"),
        "topics": Param([""], "topics to record; empty = every discovered topic"),
        "exclude": Param("", "regex (full match) of topic names to skip in all-topics mode"),
        "chunk_size": Param(DEFAULT_CHUNK_SIZE, "uncompressed bytes per MCAP chunk", 1, 2**31 - 1),
        "compression": Param("zstd", "chunk compression", choices=("zstd", "lz4", "none")),
        "flush_period": Param(1.0, "s; write the open chunk at least this often (0 = only when full)", 0.0, 3600.0),
        "discovery_period": Param(0.1, "s between graph scans for new topics", 0.0, 60.0, lo_open=True),
        "qos_depth": Param(1000, "subscription queue depth", 1, 1_000_000),
        "batch_period": Param(
            0.01, "s to wait after a wake-up before taking every queued message (0 = no batching)", 0.0, 1.0
        ),
    }


class Recorder(ConfigNode):
    """Subscribe raw to the selected topics and write every message to one MCAP file."""

    def __init__(self) -> None:
        super().__init__("recorder")
        p = declare_config(self, recorder_parameters(), readme="README.md, section Bags")
        self.output = Path(p["output"])
        self.wanted: List[str] = [t for t in (p["topics"] or []) if t]
        self.wanted = [t if t.startswith("/") else "/" + t for t in self.wanted]
        try:
            self.exclude = re.compile(p["exclude"]) if p["exclude"] else None
        except re.error as exc:
            raise UsageError(f"parameter exclude: invalid regex ({exc})") from None
        self.qos_depth = int(p["qos_depth"])
        self.batch_period = float(p["batch_period"])
        # DDS receive times are system-clock times: valid log times unless the node runs on simulated time
        self._receive_time_ok = not self.get_parameter("use_sim_time").value
        try:
            self.writer = Ros2McapWriter(
                self.output,
                chunk_size=int(p["chunk_size"]),
                compression=p["compression"],
                overwrite=bool(p["overwrite"]),
            )
        except FileExistsError:
            raise UsageError(
                f"parameter output: {self.output} exists; refusing to overwrite a recording "
                "(choose another output or pass -p overwrite:=true)"
            ) from None
        except OSError as exc:
            raise UsageError(f"parameter output: {os_error_message(exc)}") from None

        self._subs: Dict[str, object] = {}
        self._callbacks: Dict[str, object] = {}
        self._skipped: Dict[str, str] = {}
        self.get_logger().info(
            f"recording {'topics ' + ', '.join(self.wanted) if self.wanted else 'all topics'} to {self.writer.part} "
            f"(renamed to {self.output} when closed; after a crash: haql-bag-recover {self.writer.part})"
        )
        # discovery and flushes run on wall time, even with use_sim_time (the simulated clock may stand still)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        try:
            self._scan_timer = self.create_timer(float(p["discovery_period"]), self._scan, clock=self._steady)
            flush_period = float(p["flush_period"])
            self._flush_timer = (
                self.create_timer(flush_period, self.writer.flush, clock=self._steady) if flush_period > 0 else None
            )
            self._scan()
        except BaseException:  # e.g. stopped during start-up: still a complete (empty) bag, never a stray .part
            self.writer.close()
            raise

    # -- discovery --------------------------------------------------------------------------
    def _candidates(self) -> List[Tuple[str, str]]:
        found = []
        for topic, types in self.get_topic_names_and_types():
            if self.wanted:
                if topic not in self.wanted:
                    continue
            elif is_hidden(topic) or (self.exclude is not None and self.exclude.fullmatch(topic)):
                continue
            found.append((topic, types[0]))
            if len(types) > 1 and topic not in self._skipped:
                self.get_logger().warning(f"{topic} has several types {types}; recording {types[0]}")
        return found

    def _scan(self) -> None:
        for topic, type_name in self._candidates():
            if topic in self._subs or topic in self._skipped:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            publishers = [
                e for e in publishers if e.node_name != self.get_name() or e.node_namespace != self.get_namespace()
            ]
            if not publishers:
                continue  # a subscription-only topic: wait for a publisher to learn its QoS
            self._subscribe(topic, type_name, publishers)

    def _subscribe(self, topic: str, type_name: str, publishers) -> None:
        try:
            msg_type = import_message_type(type_name)
        except (ImportError, AttributeError, ValueError) as exc:
            self._skip(topic, f"type {type_name} not importable ({exc})")
            return
        offered = [e.qos_profile for e in publishers]
        type_hash = next((type_hash_string(e.topic_type_hash) for e in publishers), "")
        try:
            record = self.writer.add_topic(topic, type_name, qos_profiles_to_yaml(offered), type_hash)
        except DefinitionNotFound as exc:
            self._skip(topic, f"no .msg/.idl definition installed for {exc}")
            return
        qos = adapt_request_to_offers(offered, depth=self.qos_depth)
        holder: list = []
        callback = self._make_callback(record, holder)
        sub = self.create_subscription(msg_type, topic, callback, qos, raw=True)
        holder.append(sub)
        self._subs[topic] = sub
        self._callbacks[topic] = callback
        self.get_logger().info(f"subscribed to {topic} [{type_name}]")

    def _skip(self, topic: str, why: str) -> None:
        self._skipped[topic] = why
        self.get_logger().warning(f"not recording {topic}: {why}")

    def _make_callback(self, record: TopicRecord, holder: list):
        """Callback that writes the message, then takes the rest of the queue(s) directly.

        rclpy's executor takes one message per ready subscription per wait, at ~0.3 ms of Python per
        wake-up; taking the queue directly (``take_message``, as the executor itself does) multiplies the
        throughput, so bursts do not overflow the queue. With ``batch_period`` > 0 the callback first
        waits that long and then empties every topic's queue (one wake-up per batch), sorted by receive time.
        Readers order by log time (MCAP message indexes); the file itself is not strictly in log-time order
        across batches, as with the unbatched recorder.
        """
        writer = self.writer

        def write(data: bytes, info: dict, t_log: Optional[int] = None) -> None:
            seq = info.get("publication_sequence_number", 0) or record.message_count + 1
            writer.write(
                record,
                data,
                self._log_time(info) if t_log is None else t_log,
                int(info.get("source_timestamp", 0)),
                seq,
            )

        def take(limit: Optional[int] = None) -> list:
            return take_queued(holder[0], limit, raw=True)

        def drain(limit: Optional[int] = None) -> int:
            taken = take(limit)
            for data, info in taken:
                write(data, info)
            return len(taken)

        def on_message(data: bytes, info: dict) -> None:
            if self.batch_period <= 0:
                write(data, info)
                drain(self.qos_depth)
                return
            time.sleep(self.batch_period)
            self._write_batch([(self._log_time(info), write, data, info)])

        on_message.drain = drain
        on_message.take = take
        on_message.write = write
        return on_message

    def _log_time(self, info: dict) -> int:
        """Log time of a message: its DDS receive time (system clock), else (sim time, none given) the clock now."""
        received = int(info.get("received_timestamp", 0) or 0) if self._receive_time_ok else 0
        return received or self.get_clock().now().nanoseconds

    def _write_batch(self, batch: list) -> None:
        """Take every queued message of every topic, write ``batch`` + them sorted by log time."""
        for cb in self._callbacks.values():
            batch.extend((self._log_time(info), cb.write, data, info) for data, info in cb.take(self.qos_depth))
        batch.sort(key=lambda item: item[0])
        for t_log, write, data, info in batch:
            write(data, info, t_log)

    # -- shutdown ---------------------------------------------------------------------------
    def on_shutdown(self) -> None:
        """Write what is still queued, close the file (run_node calls this on every exit path).

        Messages already received by DDS (acknowledged to their publisher) but not yet taken
        are drained first, so a stop right after a burst loses nothing.
        """
        late = 0
        for topic, callback in self._callbacks.items():
            try:
                late += callback.drain()
            except Exception as exc:  # noqa: BLE001 - a dead handle must not prevent closing the file
                print(f"recorder: could not drain {topic} at shutdown ({exc})", file=sys.stderr, flush=True)
        self.writer.close()
        if late:
            print(f"recorder: wrote {late} queued messages at shutdown", file=sys.stderr, flush=True)
        counts = ", ".join(f"{t.name}: {t.message_count}" for t in self.writer.topics.values())
        print(
            f"recorder: wrote {self.writer.message_count} messages to {self.output} ({counts or 'no topics'})",
            file=sys.stderr,
            flush=True,
        )


def main(args: Optional[List[str]] = None) -> int:
    """Console entry point (``ros2 run haql_ros recorder``)."""
    sys.exit(run_node(Recorder, args=args, name="recorder"))


if __name__ == "__main__":
    main()
