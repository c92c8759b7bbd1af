"""Conversions between the simulator core types and ROS messages (no logic, no node)."""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose2D as Pose2DMsg
from haql_core.occupancy_map import OccupancyMap
from haql_core.robot import Pose2D
from haql_ros.conversions import set_yaw, stamp_from_ns, stamp_to_ns
from nav_msgs.msg import OccupancyGrid, Odometry
from rosgraph_msgs.msg import Clock

from haql_msgs.msg import SonarArray


__all__ = [
    "clock_msg",
    "occupancy_grid_msg",
    "odometry_msg",
    "pose2d_from_msg",
    "pose2d_to_msg",
    "sonar_msg",
    "stamp_from_ns",
    "stamp_to_ns",
]

MAP_FRAME, ODOM_FRAME, BASE_FRAME = "map", "odom", "base_link"


def pose2d_to_msg(pose: Pose2D) -> Pose2DMsg:
    """geometry_msgs/Pose2D from a core pose."""
    return Pose2DMsg(x=float(pose.x), y=float(pose.y), theta=float(pose.theta))


def pose2d_from_msg(msg: Pose2DMsg) -> Pose2D:
    """Core pose from geometry_msgs/Pose2D."""
    return Pose2D(float(msg.x), float(msg.y), float(msg.theta))


def odometry_msg(
    pose: Pose2D, stamp: Time, frame_id: str, covariance: np.ndarray | None = None, child: str = BASE_FRAME
) -> Odometry:
    """nav_msgs/Odometry of a planar pose (child frame ``child``); ``covariance`` is 3x3 over (x, y, theta).

    The 6x6 pose covariance (x, y, z, roll, pitch, yaw) gets the planar block; z/roll/pitch are fixed
    (variance 0). Twist is zero: the robot is at rest after every macro-action.
    """
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.child_frame_id = child
    msg.pose.pose.position.x = float(pose.x)
    msg.pose.pose.position.y = float(pose.y)
    set_yaw(msg.pose.pose.orientation, pose.theta)
    if covariance is not None:
        cov6 = np.zeros((6, 6))
        idx = [0, 1, 5]
        cov6[np.ix_(idx, idx)] = covariance
        msg.pose.covariance = cov6.ravel().tolist()
    return msg


def sonar_msg(
    ranges: np.ndarray,
    mounts: np.ndarray,
    cone_width: float,
    min_range: float,
    max_range: float,
    stamp: Time,
    frame_id: str = BASE_FRAME,
) -> SonarArray:
    """haql_msgs/SonarArray in ``frame_id`` (base_link); ``mounts`` is (n, 3): x, y, beam angle of each sonar."""
    msg = SonarArray()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.ranges = [float(r) for r in ranges]
    msg.beam_angles = [float(a) for a in mounts[:, 2]]
    msg.mount_x = [float(v) for v in mounts[:, 0]]
    msg.mount_y = [float(v) for v in mounts[:, 1]]
    msg.cone_width = float(cone_width)
    msg.min_range = float(min_range)
    msg.max_range = float(max_range)
    return msg


def occupancy_grid_msg(occ_map: OccupancyMap, stamp: Time) -> OccupancyGrid:
    """nav_msgs/OccupancyGrid of a map (row-major from the lowest y, as the core array)."""
    msg = OccupancyGrid()
    msg.header.stamp = stamp
    msg.header.frame_id = MAP_FRAME
    msg.info.map_load_time = stamp
    msg.info.resolution = float(occ_map.resolution)
    msg.info.width = occ_map.cols
    msg.info.height = occ_map.rows
    msg.info.origin.position.x = float(occ_map.origin[0])
    msg.info.origin.position.y = float(occ_map.origin[1])
    msg.info.origin.orientation.w = 1.0
    msg.data = occ_map.occupancy_values().ravel().tolist()
    return msg


def clock_msg(stamp: Time) -> Clock:
    """rosgraph_msgs/Clock."""
    return Clock(clock=stamp)
