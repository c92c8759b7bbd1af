"""Conversions between ROS messages and the MCL core types (no algorithm logic here)."""

from __future__ import annotations

import math
import struct

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose, PoseArray, PoseWithCovarianceStamped
from haql_core.occupancy_map import OccupancyMap
from haql_ros.conversions import set_yaw, stamp_from_ns, stamp_to_ns, yaw_from_quaternion

from .core import LocalizationError, PoseEstimate, SonarGeometry

__all__ = [
    "estimate_to_msg",
    "map_from_occupancy_grid",
    "particles_to_msg",
    "pose_from_pose_msg",
    "sonar_geometry_from_msg",
    "stamp_from_ns",
    "stamp_to_ns",
    "yaw_from_quaternion",
]

OCCUPIED_THRESHOLD = 65
"""OccupancyGrid values at or above this are obstacles (map_server's occupied_thresh 0.65); -1 is unknown."""


def pose_from_pose_msg(pose: Pose) -> tuple[float, float, float]:
    """geometry_msgs/Pose -> (x, y, theta)."""
    return float(pose.position.x), float(pose.position.y), yaw_from_quaternion(pose.orientation)


def covariance_3x3(cov6: np.ndarray | list) -> np.ndarray:
    """(x, y, yaw) block of a row-major 6x6 pose covariance."""
    c = np.asarray(cov6, dtype=np.float64).reshape(6, 6)
    idx = [0, 1, 5]
    return c[np.ix_(idx, idx)]


def estimate_to_msg(est: PoseEstimate, stamp: Time, frame_id: str) -> PoseWithCovarianceStamped:
    """PoseEstimate -> geometry_msgs/PoseWithCovarianceStamped (6x6 covariance, x/y/yaw entries filled)."""
    msg = PoseWithCovarianceStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.pose.pose.position.x = float(est.x)
    msg.pose.pose.position.y = float(est.y)
    set_yaw(msg.pose.pose.orientation, est.theta)
    cov = np.zeros((6, 6))
    idx = [0, 1, 5]
    cov[np.ix_(idx, idx)] = est.covariance
    msg.pose.covariance = cov.ravel().tolist()
    return msg


def particles_to_cdr(particles: np.ndarray, stamp_ns: int, frame_id: str) -> bytes:
    """Serialized geometry_msgs/PoseArray (CDR, little endian) of a particle array (n, 3), built with numpy.

    The same bytes as ``rclpy.serialization.serialize_message(particles_to_msg(...))`` (tested), ~100x
    faster: building one Python ``Pose`` per particle cost the node 90 ms per 10,000-particle cloud.
    Publish it with ``Publisher.publish(bytes)``.
    """
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    name = frame_id.encode() + b"\0"
    head = struct.pack("<4siiI", b"\x00\x01\x00\x00", sec, nanosec, len(name)) + name
    body_off = len(head) - 4  # CDR alignment counts from after the encapsulation
    head += b"\0" * (-body_off % 4)
    n = int(particles.shape[0])
    head += struct.pack("<I", n)
    body_off = len(head) - 4
    if n:
        head += b"\0" * (-body_off % 8)  # doubles align to 8
    poses = np.zeros((n, 7), dtype="<f8")
    poses[:, 0] = particles[:, 0]
    poses[:, 1] = particles[:, 1]
    half = 0.5 * np.asarray(particles[:, 2], dtype=np.float64)
    poses[:, 5] = np.sin(half)
    poses[:, 6] = np.cos(half)
    return head + poses.tobytes()


def particles_to_msg(particles: np.ndarray, stamp: Time, frame_id: str) -> PoseArray:
    """Particle array (n, 3) -> geometry_msgs/PoseArray."""
    msg = PoseArray()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    poses = []
    half = 0.5 * particles[:, 2]
    sz, cz = np.sin(half), np.cos(half)
    for (x, y, _), s, c in zip(particles.tolist(), sz.tolist(), cz.tolist()):
        p = Pose()
        p.position.x, p.position.y = x, y
        p.orientation.z, p.orientation.w = s, c
        poses.append(p)
    msg.poses = poses
    return msg


def map_from_occupancy_grid(msg) -> OccupancyMap:
    """nav_msgs/OccupancyGrid -> OccupancyMap (rows from the lowest y, as the message data).

    Raises:
        LocalizationError: empty grid, data size mismatch, bad resolution or a rotated origin.
    """
    # OccupancyGrid.info.resolution is float32: 0.05 arrives as 0.05000000074505806. Take the shortest decimal
    # that the float32 represents (the value the map's yaml gave), so the filter's grid equals the map's.
    w, h, res = int(msg.info.width), int(msg.info.height), float(str(np.float32(msg.info.resolution)))
    if w == 0 or h == 0:
        raise LocalizationError("map topic: the occupancy grid is empty")
    if not (res > 0 and math.isfinite(res)):
        raise LocalizationError(f"map topic: resolution must be positive, got {res}")
    data = np.asarray(msg.data, dtype=np.int16)
    if data.size != w * h:
        raise LocalizationError(f"map topic: {data.size} cells for a {w} x {h} grid")
    if abs(yaw_from_quaternion(msg.info.origin.orientation)) > 1e-6:
        raise LocalizationError("map topic: rotated map origins are not supported")
    grid = data.reshape(h, w)
    unknown = grid < 0
    occupied = (grid >= OCCUPIED_THRESHOLD) | unknown
    return OccupancyMap(
        occupied=occupied,
        unknown=unknown,
        resolution=res,
        origin=(float(msg.info.origin.position.x), float(msg.info.origin.position.y)),
        source="map topic",
    )


def sonar_geometry_from_msg(msg, mount_xy: np.ndarray) -> SonarGeometry:
    """haql_msgs/SonarArray (beam angles, mounts, cone, range limits) -> SonarGeometry.

    The mount positions come from the message (``mount_x``/``mount_y``) when it carries them, else from
    ``mount_xy`` (n, 2), the node's ``sonar_mount_xy`` parameter.

    Raises:
        LocalizationError: the arrays of the message (or the message and ``mount_xy``) disagree on the number
            of sonars.
    """
    angles = np.asarray(msg.beam_angles, dtype=np.float64)
    if angles.size != len(msg.ranges):
        raise LocalizationError(f"sonar: {len(msg.ranges)} ranges but {angles.size} beam angles")
    if len(msg.mount_x) or len(msg.mount_y):
        if len(msg.mount_x) != angles.size or len(msg.mount_y) != angles.size:
            raise LocalizationError(
                f"sonar: {angles.size} beams but {len(msg.mount_x)} mount_x and {len(msg.mount_y)} mount_y values"
            )
        mount_xy = np.column_stack([np.asarray(msg.mount_x, np.float64), np.asarray(msg.mount_y, np.float64)])
    if mount_xy.shape[0] != angles.size:
        raise LocalizationError(
            f"sonar: {angles.size} beams but parameter sonar_mount_xy gives {mount_xy.shape[0]} mount positions"
        )
    mounts = np.column_stack([mount_xy, angles])
    return SonarGeometry(mounts, float(msg.cone_width), float(msg.min_range), float(msg.max_range))
