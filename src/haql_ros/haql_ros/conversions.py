"""Message helpers shared by every node: stamps <-> integer nanoseconds, yaw <-> geometry_msgs/Quaternion."""

from __future__ import annotations

from builtin_interfaces.msg import Time
from haql_core.robot import quaternion_to_yaw, yaw_to_quaternion

__all__ = ["set_yaw", "stamp_from_ns", "stamp_to_ns", "yaw_from_quaternion"]

_NS = 1_000_000_000


def stamp_from_ns(ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds."""
    sec, nanosec = divmod(int(ns), _NS)
    return Time(sec=sec, nanosec=nanosec)


def stamp_to_ns(stamp: Time) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return int(stamp.sec) * _NS + int(stamp.nanosec)


def yaw_from_quaternion(q) -> float:
    """Yaw of a geometry_msgs/Quaternion (:func:`haql_core.robot.quaternion_to_yaw`)."""
    return quaternion_to_yaw(q.x, q.y, q.z, q.w)


def set_yaw(q, yaw: float) -> None:
    """Set a geometry_msgs/Quaternion in place to a rotation by ``yaw`` about z."""
    q.x, q.y, q.z, q.w = yaw_to_quaternion(yaw)
