"""Deterministic test messages of several types, shared by helper publishers and the tests.

Values are exactly representable in float32 so CDR round trips compare equal.
"""

from __future__ import annotations

from typing import Any, Callable, Dict, Tuple

from geometry_msgs.msg import Pose2D
from haql_msgs.msg import LearningStep, SonarArray
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Range
from std_msgs.msg import String

KEEP_ALL_RELIABLE = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_ALL,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
KEEP_ALL_LATCHED = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_ALL,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


def _string(i: int) -> String:
    return String(data=f"message {i} \u00e9")


def _range(i: int) -> Range:
    m = Range(
        radiation_type=Range.ULTRASOUND,
        field_of_view=0.25,
        min_range=0.125,
        max_range=5.0,
        range=0.5 + 0.125 * (i % 32),
    )
    m.header.frame_id = f"sonar_{i % 8}"
    m.header.stamp.sec, m.header.stamp.nanosec = i, 1000 * i
    return m


def _sonar(i: int) -> SonarArray:
    m = SonarArray(
        ranges=[0.25 * ((i + k) % 20) for k in range(8)],
        beam_angles=[-1.5 + 0.375 * k for k in range(8)],
        cone_width=0.5,
        min_range=0.125,
        max_range=5.0,
    )
    m.header.frame_id = "base_link"
    m.header.stamp.sec = 100 + i
    return m


def _step(i: int) -> LearningStep:
    m = LearningStep(
        algorithm="haql" if i % 2 else "q",
        session=3,
        episode=1 + i // 10,
        step=1 + i % 10,
        state=i * 7,
        action=i % 4,
        next_state=i * 7 + 1,
        reward=-1.0 if i % 3 else 10.0,
        heuristic_active=bool(i % 2),
        heuristic_action=bool(i % 3),
        exploratory=not i % 5,
        bumped=i % 4 == 1,
        estimate=Pose2D(x=0.5 * i, y=-0.25 * i, theta=0.125),
        ground_truth=Pose2D(x=1.0, y=2.0, theta=-0.5),
    )
    m.header.stamp.sec = i
    return m


#: topic -> (message factory, type name, publisher QoS)
STREAMS: Dict[str, Tuple[Callable[[int], Any], str, QoSProfile]] = {
    "/test/chatter": (_string, "std_msgs/msg/String", KEEP_ALL_RELIABLE),
    "/test/range": (_range, "sensor_msgs/msg/Range", KEEP_ALL_RELIABLE),
    "/test/sonar": (_sonar, "haql_msgs/msg/SonarArray", KEEP_ALL_RELIABLE),
    "/test/steps": (_step, "haql_msgs/msg/LearningStep", KEEP_ALL_LATCHED),
}


def message(topic: str, i: int) -> Any:
    """The ``i``-th message of ``topic``."""
    return STREAMS[topic][0](i)


def plain(obj: Any) -> Any:
    """Nested plain-python value of a ROS message (rclpy or mcap_ros2 decoded) for comparison."""
    if hasattr(obj, "get_fields_and_field_types"):
        return {k: plain(getattr(obj, k)) for k in obj.get_fields_and_field_types()}
    if hasattr(obj, "__slots__") and not isinstance(obj, (str, bytes)) and type(obj).__module__ != "builtins":
        return {k.lstrip("_"): plain(getattr(obj, k)) for k in obj.__slots__}
    if isinstance(obj, (list, tuple)) or type(obj).__name__ in ("array", "ndarray"):
        return [plain(v) for v in obj]
    if isinstance(obj, (bytes, bytearray)):
        return list(obj)
    return obj
