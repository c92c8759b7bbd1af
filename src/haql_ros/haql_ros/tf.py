"""TF for the planar robot: ``/tf`` and ``/tf_static`` as tf2_ros broadcasters publish them.

The frames of the graph (REP 105):

* ``odom -> base_link``: the simulator's drifting odometry (simulator node);
* ``map -> base_link_truth``: the simulator's ground truth, a frame of its own (simulator node);
* ``map -> odom``: the localization estimate composed with the odometry of the same stamp,
  ``T(map, odom) = T(map, base_link) * T(odom, base_link)^-1``, as nav2_amcl publishes it (mcl node);
* ``base_link -> sonar_k`` (static): the sonar mounts, ``k`` in the order of ``SonarArray.ranges`` (mcl node).

QoS as tf2_ros: :data:`TF_QOS` is ``DynamicBroadcasterQoS`` (reliable, volatile, keep last 100),
:data:`TF_STATIC_QOS` is ``StaticBroadcasterQoS`` (reliable, transient local, keep last 1; a static
broadcaster therefore sends all its transforms in one message). Every transform carries the sensor stamp it
was computed from. The planar helpers (:func:`compose`, :func:`invert`, :func:`map_to_odom`) are plain math.
"""

from __future__ import annotations

import math
from typing import Iterable, Sequence

from geometry_msgs.msg import TransformStamped
from haql_core.robot import wrap_angle
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from tf2_msgs.msg import TFMessage

from .conversions import set_yaw

__all__ = [
    "BASE_FRAME",
    "MAP_FRAME",
    "ODOM_FRAME",
    "TF_QOS",
    "TF_STATIC_QOS",
    "TRUTH_FRAME",
    "compose",
    "invert",
    "map_to_odom",
    "sonar_frame",
    "tf_message",
    "transform",
]

MAP_FRAME, ODOM_FRAME, BASE_FRAME, TRUTH_FRAME = "map", "odom", "base_link", "base_link_truth"

TF_QOS = QoSProfile(
    depth=100,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
TF_STATIC_QOS = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

Pose = Sequence[float]  # (x, y, theta)


def compose(a: Pose, b: Pose) -> tuple[float, float, float]:
    """``a * b`` of two planar transforms ``(x, y, theta)`` (b expressed in a's child frame)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], float(wrap_angle(a[2] + b[2]))


def invert(a: Pose) -> tuple[float, float, float]:
    """Inverse of a planar transform ``(x, y, theta)``."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return -c * a[0] - s * a[1], s * a[0] - c * a[1], -a[2]


def map_to_odom(estimate: Pose, odom: Pose) -> tuple[float, float, float]:
    """``T(map, odom)`` from the estimate ``T(map, base_link)`` and the odometry ``T(odom, base_link)``."""
    return compose(estimate, invert(odom))


def sonar_frame(k: int) -> str:
    """Frame name of sonar ``k``."""
    return f"sonar_{k}"


def transform(parent: str, child: str, pose: Pose, stamp) -> TransformStamped:
    """geometry_msgs/TransformStamped of a planar transform (z = 0, rotation about z)."""
    t = TransformStamped()
    t.header.stamp = stamp
    t.header.frame_id = parent
    t.child_frame_id = child
    t.transform.translation.x = float(pose[0])
    t.transform.translation.y = float(pose[1])
    set_yaw(t.transform.rotation, float(pose[2]))
    return t


def tf_message(transforms: Iterable[TransformStamped]) -> TFMessage:
    """tf2_msgs/TFMessage of some transforms."""
    return TFMessage(transforms=list(transforms))
