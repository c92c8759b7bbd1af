"""QoS profiles of the stack and rosbag2-compatible QoS handling.

Profiles:
    RELIABLE: reliable, volatile, keep last 10 (commands, per-step data).
    SENSOR: best effort, volatile, keep last 5 (high-rate streams where the newest wins).
    LATCHED: reliable, transient local, keep last 1 (map, heuristic: late joiners get the last one).
    LOSSLESS: reliable, volatile, keep all (test streams and records that must not drop).

:func:`qos_profiles_to_yaml` writes the ``offered_qos_profiles`` channel metadata exactly as
rosbag2 (jazzy) does; :func:`adapt_request_to_offers` picks the subscription QoS that connects
to every publisher, like rosbag2's ``Rosbag2QoS::adapt_request_to_offers``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable, List

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

DDS_PROFILES = Path(__file__).with_name("fastdds_profiles.xml")


def use_dds_profiles() -> None:
    """Point Fast DDS at :data:`DDS_PROFILES` (service responses wait for discovery) unless the user set a file.

    Call before ``rclpy.init``: Fast DDS reads ``FASTRTPS_DEFAULT_PROFILES_FILE`` when the first participant is
    created. A user's own ``FASTRTPS_DEFAULT_PROFILES_FILE`` / ``FASTDDS_DEFAULT_PROFILES_FILE`` wins.
    """
    if not (os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE") or os.environ.get("FASTDDS_DEFAULT_PROFILES_FILE")):
        os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(DDS_PROFILES)


RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
SENSOR = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
LOSSLESS = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_ALL,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

# rmw_qos_*_policy_to_str names (rmw/qos_string_conversions.c); UNKNOWN -> "unknown" as in rosbag2.
_HISTORY = {
    HistoryPolicy.SYSTEM_DEFAULT: "system_default",
    HistoryPolicy.KEEP_LAST: "keep_last",
    HistoryPolicy.KEEP_ALL: "keep_all",
}
_RELIABILITY = {
    ReliabilityPolicy.SYSTEM_DEFAULT: "system_default",
    ReliabilityPolicy.RELIABLE: "reliable",
    ReliabilityPolicy.BEST_EFFORT: "best_effort",
}
_DURABILITY = {
    DurabilityPolicy.SYSTEM_DEFAULT: "system_default",
    DurabilityPolicy.VOLATILE: "volatile",
    DurabilityPolicy.TRANSIENT_LOCAL: "transient_local",
}
_LIVELINESS = {
    LivelinessPolicy.SYSTEM_DEFAULT: "system_default",
    LivelinessPolicy.AUTOMATIC: "automatic",
    LivelinessPolicy.MANUAL_BY_TOPIC: "manual_by_topic",
}
for _table, _enum in (
    (_RELIABILITY, ReliabilityPolicy),
    (_DURABILITY, DurabilityPolicy),
    (_LIVELINESS, LivelinessPolicy),
):
    if hasattr(_enum, "BEST_AVAILABLE"):
        _table[_enum.BEST_AVAILABLE] = "best_available"


def _policy_name(table: dict, value) -> str:
    return table.get(value, "unknown")


def _duration_yaml(value, indent: str) -> str:
    ns = value.nanoseconds if isinstance(value, Duration) else int(value)
    sec, nsec = divmod(ns, 1_000_000_000)
    return f"\n{indent}  sec: {sec}\n{indent}  nsec: {nsec}"


def qos_profiles_to_yaml(profiles: Iterable[QoSProfile]) -> str:
    """Serialize QoS profiles as rosbag2's ``offered_qos_profiles`` YAML (yaml-cpp block style).

    Keys and order as ``YAML::convert<Rosbag2QoS>::encode`` (format version 9): history, depth,
    reliability, durability, deadline, lifespan, liveliness, liveliness_lease_duration,
    avoid_ros_namespace_conventions; policies as lower-case names; durations as sec/nsec
    (infinite = 9223372036 s 854775807 ns). An empty list gives ``[]``.
    """
    items: List[str] = []
    for p in profiles:
        items.append(
            f"- history: {_policy_name(_HISTORY, p.history)}\n"
            f"  depth: {int(p.depth)}\n"
            f"  reliability: {_policy_name(_RELIABILITY, p.reliability)}\n"
            f"  durability: {_policy_name(_DURABILITY, p.durability)}\n"
            f"  deadline:{_duration_yaml(p.deadline, '  ')}\n"
            f"  lifespan:{_duration_yaml(p.lifespan, '  ')}\n"
            f"  liveliness: {_policy_name(_LIVELINESS, p.liveliness)}\n"
            f"  liveliness_lease_duration:{_duration_yaml(p.liveliness_lease_duration, '  ')}\n"
            f"  avoid_ros_namespace_conventions: {'true' if p.avoid_ros_namespace_conventions else 'false'}"
        )
    return "\n".join(items) if items else "[]"


def adapt_request_to_offers(offered: List[QoSProfile], depth: int = 1000) -> QoSProfile:
    """Subscription QoS that matches every offered publisher QoS (rosbag2's rule).

    Reliable only if every publisher is reliable, transient local only if every publisher is
    transient local. History: keep all for reliable topics (the DDS reader then never overwrites
    a sample the callback has not taken yet; keep-all reliable publishers get back-pressure
    instead of loss, keep-last publishers are never blocked), keep last ``depth`` otherwise.
    """
    reliable = bool(offered) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = bool(offered) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(
        depth=depth,
        history=HistoryPolicy.KEEP_ALL if reliable else HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )
