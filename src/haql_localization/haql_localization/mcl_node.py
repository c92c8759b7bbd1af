"""ROS 2 node ``mcl``: a thin nav2_amcl-style wrapper around :class:`haql_localization.core.MonteCarloLocalization`.

Subscribes ``odom`` (nav_msgs/Odometry) and ``sonar`` (haql_msgs/SonarArray), matched by header stamp (a pair
with the stamp of the last processed one is a repeat and is skipped); the map
comes from the ``map`` topic (transient local) or the ``map_yaml`` parameter. Publishes ``mcl_pose``
(geometry_msgs/PoseWithCovarianceStamped, one per sensor update, stamped with the sensor stamp) and
``particle_cloud`` (geometry_msgs/PoseArray, every ``particle_cloud_every`` updates) and, with ``tf_broadcast``
(default true, as nav2_amcl), ``/tf`` ``map -> odom`` with every estimate (the estimate composed with the odometry
of the same stamp) and ``/tf_static`` ``base_link -> sonar_k`` from the sonar mounts of the first SonarArray
(:mod:`haql_ros.tf`). Services
``reinitialize_global_localization`` and ``request_nomotion_update`` (std_srvs/Empty) and ``set_initial_pose``
(haql_msgs/SetInitialPose: ``global_localization`` or a pose with covariance); topic ``initialpose``
(geometry_msgs/PoseWithCovarianceStamped) as in nav2. Parameters = the fields of
:class:`haql_localization.core.MclConfig` plus the node parameters below. Reference:
``src/haql_localization/README.md``.
"""

from __future__ import annotations

import dataclasses
import math
from collections import OrderedDict

import numpy as np
from geometry_msgs.msg import PoseArray, PoseWithCovarianceStamped
from haql_core.occupancy_map import MapFormatError, load_map
from haql_ros.intake import take_queued
from haql_core.params import Param, ParamError, build_config
from haql_core.robot import SONAR_MOUNTS
from haql_ros.node_main import UsageError, main_wrapper
from haql_ros.params import ConfigNode, declare_config
from haql_ros.qos import LATCHED, RELIABLE, SENSOR
from haql_ros import tf
from haql_ros.robots import HOST_PARAMETERS, RobotHost, RobotPort, frame, offer_when_matched
from nav_msgs.msg import OccupancyGrid, Odometry
from std_srvs.srv import Empty

from haql_msgs.msg import SonarArray
from haql_msgs.srv import SetInitialPose

from . import conversions as conv
from .core import LocalizationError, MclConfig, MonteCarloLocalization, mcl_parameters

__all__ = ["MclNode", "MclRobot", "main"]

P2DX_MOUNT_XY = [float(v) for v in SONAR_MOUNTS[:, :2].ravel()]
"""x0, y0, x1, y1, ... of the Pioneer 2DX sonars in base_link (:data:`haql_core.robot.SONAR_MOUNTS`)."""

NODE_PARAMETERS = {
    "map_yaml": Param("", "map_server yaml of the map; empty = take the map from the 'map' topic (transient local)"),
    "sonar_mount_xy": Param(
        P2DX_MOUNT_XY,
        "x0, y0, x1, y1, ... position of each sonar in base_link (m), in the "
        "order of SonarArray.ranges, used when a SonarArray carries no mount_x/mount_y; beam "
        "angles, cone width and range limits come from the messages",
    ),
    "global_frame_id": Param("map", "frame_id of mcl_pose and particle_cloud"),
    "particle_cloud_every": Param(5, "publish particle_cloud every this many sensor updates (0 = never)", 0, 10**9),
    "initial_pose": Param(
        [0.0],
        "[x, y, theta] to start from set_initial_pose with the initial_cov_* variances "
        "(must lie in a free cell of the map); anything else starts from global localization",
    ),
    "max_pending": Param(50, "unmatched odom/sonar messages kept while waiting for their partner", 1, 10**6),
    "tf_broadcast": Param(
        True,
        "publish map -> odom on /tf with every estimate and base_link -> sonar_k on "
        "/tf_static (nav2_amcl's tf_broadcast)",
    ),
    "odom_frame_id": Param("odom", "frame of the odometry (the child of map -> odom)"),
    "base_frame_id": Param("base_link", "robot frame (the parent of the sonar frames)"),
    "robot_radius": Param(
        0.25,
        "m; a map_yaml map must have a free spot this far from every wall (the robot fits somewhere); 0 = no check",
        0.0,
        10.0,
    ),
}


def check_map(occupancy_map, radius: float) -> None:
    """Raise :class:`UsageError` if no free cell of the map is at least ``radius`` from every occupied cell."""
    from scipy.ndimage import distance_transform_edt

    free = ~np.asarray(occupancy_map.occupied, dtype=bool)
    if not free.any():
        raise UsageError(f"{occupancy_map.source}: the map has no free cell")
    if radius > 0:
        padded = np.pad(free, 1, constant_values=False)  # outside the map counts as a wall
        clearance = distance_transform_edt(padded)[1:-1, 1:-1] * float(occupancy_map.resolution)
        if clearance.max() < radius:
            raise UsageError(
                f"{occupancy_map.source}: the robot (radius {radius:g} m) fits nowhere: the widest free "
                f"spot is {clearance.max():.2f} m from a wall"
            )


class MclRobot:
    """The filter of one robot: its sensor matching, estimates, services, under the robot's namespace."""

    def __init__(self, node: "MclNode", name: str, config: MclConfig, initial_pose=None):
        self.node = node
        self.config = config
        self.port = port = RobotPort(node, name)
        self.name = name
        self._frame = node.global_frame
        self._odom_frame = frame(port.prefix, node.odom_frame)
        self._base_frame = frame(port.prefix, node.base_frame)
        self._initial_pose = initial_pose
        self.mcl: MonteCarloLocalization | None = None
        self._geometry = None
        self._geometry_key = None
        self._odom: OrderedDict[int, tuple] = OrderedDict()
        self._sonar: OrderedDict[int, SonarArray] = OrderedDict()
        self._waiting: list[tuple[int, tuple, SonarArray]] = []  # matched pairs waiting for the map
        self._last = None  # (stamp_ns, odom, ranges) of the last processed pair
        self._updates = 0
        self.pub_pose = port.publisher(PoseWithCovarianceStamped, "mcl_pose", RELIABLE)
        self.pub_cloud = port.publisher(PoseArray, "particle_cloud", SENSOR)
        self.sub_odom = port.subscription(Odometry, "odom", self._on_odom, RELIABLE)
        self.sub_sonar = port.subscription(SonarArray, "sonar", self._on_sonar, RELIABLE)
        port.subscription(PoseWithCovarianceStamped, "initialpose", self._on_initialpose, RELIABLE)

        def offer() -> None:
            port.service(Empty, "reinitialize_global_localization", self._on_global)
            port.service(Empty, "request_nomotion_update", self._on_nomotion)
            port.service(SetInitialPose, "set_initial_pose", self._on_set_initial_pose)

        offer_when_matched(node, port, node.wait_for_subscribers, offer, also=node.tf_publishers)

    @property
    def _map(self):
        return self.node.map

    def log(self):
        """The node's logger."""
        return self.node.get_logger()

    def _where(self) -> str:
        return f"robot {self.name}: " if self.name else ""

    def map_changed(self) -> None:
        """The node's map changed: rebuild the filter on the next sensor pair."""
        self.mcl = None
        self._drain()

    def _on_odom(self, msg: Odometry) -> None:
        self._add_odom(msg)
        self._take_queued()

    def _on_sonar(self, msg: SonarArray) -> None:
        self._add_sonar(msg)
        self._take_queued()

    def _add_odom(self, msg: Odometry) -> None:
        self._odom[conv.stamp_to_ns(msg.header.stamp)] = conv.pose_from_pose_msg(msg.pose.pose)

    def _add_sonar(self, msg: SonarArray) -> None:
        self._sonar[conv.stamp_to_ns(msg.header.stamp)] = msg

    def _take_queued(self) -> None:
        """Take the partner already queued (one wake-up per sensor pair instead of two), then match."""
        for msg, _ in take_queued(self.sub_odom):
            self._add_odom(msg)
        for msg, _ in take_queued(self.sub_sonar):
            self._add_sonar(msg)
        self._match()

    def _match(self) -> None:
        for stamp in sorted(set(self._odom) & set(self._sonar)):
            odom, sonar = self._odom.pop(stamp), self._sonar.pop(stamp)
            for buf in (self._odom, self._sonar):  # partners of older stamps will not come any more
                for old in [s for s in buf if s < stamp]:
                    del buf[old]
            self._waiting.append((stamp, odom, sonar))
        max_pending = self.node.max_pending
        for buf in (self._odom, self._sonar):
            while len(buf) > max_pending:
                buf.popitem(last=False)
        self._waiting = self._waiting[-max_pending:]
        self._drain()

    def _drain(self) -> None:
        if self._map is None:
            return
        while self._waiting:
            stamp, odom, sonar = self._waiting.pop(0)
            self._process(stamp, odom, sonar)

    def _ensure_filter(self, sonar: SonarArray) -> bool:
        key = (
            bytes(sonar.beam_angles),
            bytes(sonar.mount_x),
            bytes(sonar.mount_y),
            sonar.cone_width,
            sonar.min_range,
            sonar.max_range,
            len(sonar.ranges),
        )
        if self.mcl is not None and key == self._geometry_key:
            return True  # the same sonar description as the last message (the usual case): nothing to check
        try:
            geometry = conv.sonar_geometry_from_msg(sonar, self.node.mount_xy)
        except LocalizationError as exc:
            self.log().error(f"{self._where()}{exc}; message ignored")
            return False
        if (
            self.mcl is not None
            and self._geometry is not None
            and (
                geometry.mounts.shape == self._geometry.mounts.shape
                and np.allclose(geometry.mounts, self._geometry.mounts, atol=1e-6)
                and math.isclose(geometry.cone_width, self._geometry.cone_width, abs_tol=1e-6)
                and math.isclose(geometry.max_range, self._geometry.max_range, abs_tol=1e-6)
                and math.isclose(geometry.min_range, self._geometry.min_range, abs_tol=1e-6)
            )
        ):
            self._geometry_key = key
            return True
        if self.mcl is not None:
            self.log().warn(f"{self._where()}sonar geometry changed: rebuilding the filter")
        try:
            self.mcl = MonteCarloLocalization(self._map, geometry, self.config)
            if self._initial_pose is not None:
                self.mcl.set_initial_pose(*self._initial_pose)
        except LocalizationError as exc:
            self.log().error(f"{self._where()}cannot build the filter: {exc}")
            self.mcl = None
            return False
        self._geometry = geometry
        self._geometry_key = key
        self.node.publish_sonar_frames(
            self,
            [
                tf.transform(
                    self._base_frame, frame(self.port.prefix, tf.sonar_frame(k)), (m[0], m[1], m[2]), sonar.header.stamp
                )
                for k, m in enumerate(geometry.mounts.tolist())
            ],
        )
        if not self.name:
            self.log().info(
                f"filter built: {self._map.cols} x {self._map.rows} cells, "
                f"{geometry.n_beams} sonars, cone {math.degrees(geometry.cone_width):.1f} deg"
            )
        return True

    def _process(self, stamp: int, odom, sonar: SonarArray) -> None:
        if self._last is not None and stamp == self._last[0]:
            return  # the same pair again (the simulator's republish): it was used already
        if not self._ensure_filter(sonar):
            return
        ranges = np.asarray(sonar.ranges, dtype=np.float64)
        try:
            est = self.mcl.update(odom, ranges, stamp_ns=stamp)  # keyed randomness (MclConfig.seed)
        except LocalizationError as exc:
            self.log().error(f"{self._where()}{exc}; message ignored (stamp {stamp} ns)")
            return
        self._last = (stamp, odom, ranges)
        self._publish(est, stamp)

    def _publish(self, est, stamp: int) -> None:
        t = conv.stamp_from_ns(stamp)
        self.pub_pose.publish(conv.estimate_to_msg(est, t, self._frame))
        node = self.node
        if node.tf_broadcast and self._last is not None:  # map -> odom from the estimate and this stamp's odometry
            node.pub_tf.publish(
                tf.tf_message(
                    [
                        tf.transform(
                            self._frame, self._odom_frame, tf.map_to_odom((est.x, est.y, est.theta), self._last[1]), t
                        )
                    ]
                )
            )
        self._updates += 1
        if node.cloud_every > 0 and self._updates % node.cloud_every == 0:
            self.pub_cloud.publish(conv.particles_to_cdr(self.mcl.particles, stamp, self._frame))

    # ---------------------------------------------------------------------------------------- services
    def _on_global(self, request, response):
        if self.mcl is None:
            if not self.name:
                self.log().warn("reinitialize_global_localization: no filter yet (waiting for map and sonar)")
            self._initial_pose = None
            return response
        self.mcl.global_localization()
        if not self.name:
            self.log().info("global localization: particles spread over the free space")
        return response

    def _on_nomotion(self, request, response):
        if self.mcl is None or self._last is None:
            self.log().warn(f"{self._where()}request_nomotion_update: no sensor data yet")
            return response
        stamp, odom, ranges = self._last
        self._publish(self.mcl.update(odom, ranges, force=True), stamp)
        return response

    def _set_pose(self, x, y, theta, cov=None) -> str:
        if self.mcl is None:
            if self._map is None or not bool(self._map.contains(x, y)):
                return f"initial pose ({x:.3f}, {y:.3f}) rejected: no map yet or outside the map"
            self._initial_pose = [x, y, theta]
            return ""
        self.mcl.set_initial_pose(x, y, theta, cov)
        return ""

    def _on_set_initial_pose(self, request, response):
        try:
            if request.global_localization:
                if self.mcl is not None:
                    self.mcl.global_localization()
                else:
                    self._initial_pose = None
                err = ""
            else:
                x, y, th = conv.pose_from_pose_msg(request.pose.pose)
                cov = conv.covariance_3x3(request.pose.covariance)
                err = self._set_pose(x, y, th, cov if np.any(cov) else None)
        except LocalizationError as exc:
            err = str(exc)
        response.success = not err
        response.message = err or "ok"
        if self.mcl is not None:
            e = self.mcl.estimate
            response.estimate.x, response.estimate.y, response.estimate.theta = e.x, e.y, e.theta
        if err:
            self.log().error(f"{self._where()}set_initial_pose: {err}")
        return response

    def _on_initialpose(self, msg: PoseWithCovarianceStamped) -> None:
        x, y, th = conv.pose_from_pose_msg(msg.pose.pose)
        cov = conv.covariance_3x3(msg.pose.covariance)
        try:
            err = self._set_pose(x, y, th, cov if np.any(cov) else None)
        except LocalizationError as exc:
            err = str(exc)
        if err:
            self.log().error(f"{self._where()}initialpose: {err}")
        else:
            self.log().info(f"{self._where()}initial pose set to ({x:.3f}, {y:.3f}, {th:.3f})")

    def close(self) -> None:
        """Deliver the last estimates, destroy the robot's entities and its static frames."""
        self.port.close()
        self.node.publish_sonar_frames(self, [])


class MclNode(ConfigNode):
    """The MCL node (see the module docstring)."""

    def __init__(self):
        super().__init__("mcl")
        table = {**mcl_parameters(), **NODE_PARAMETERS, **HOST_PARAMETERS}
        p = declare_config(self, table, readme="src/haql_localization/README.md")
        try:
            self.config = build_config(MclConfig, table, p)
        except ParamError as exc:
            raise UsageError(str(exc)) from None
        mount_xy = np.asarray(p["sonar_mount_xy"], dtype=np.float64)
        if mount_xy.size == 0 or mount_xy.size % 2 or not np.all(np.isfinite(mount_xy)):
            raise UsageError(f"parameter sonar_mount_xy: expected x, y pairs, got {mount_xy.size} numbers")
        self.mount_xy = mount_xy.reshape(-1, 2)
        self.global_frame = str(p["global_frame_id"])
        self.cloud_every = int(p["particle_cloud_every"])
        self.tf_broadcast = bool(p["tf_broadcast"])
        self.odom_frame, self.base_frame = str(p["odom_frame_id"]), str(p["base_frame_id"])
        self.max_pending = max(1, int(p["max_pending"]))
        self.wait_for_subscribers = int(p["wait_for_subscribers"])
        init = list(p["initial_pose"])
        initial_pose = init if len(init) == 3 else None
        self.map = None
        if p["map_yaml"]:
            try:
                self.map = load_map(p["map_yaml"])
            except MapFormatError as exc:
                raise UsageError(str(exc)) from None
            check_map(self.map, float(p["robot_radius"]))
            if initial_pose is not None and not bool(self.map.is_free(*initial_pose[:2])):
                raise UsageError(
                    f"parameter initial_pose: ({initial_pose[0]:g}, {initial_pose[1]:g}) is "
                    f"outside the free space of {p['map_yaml']}"
                )
        elif initial_pose is not None and not all(math.isfinite(v) for v in initial_pose):
            raise UsageError("parameter initial_pose: must be finite")
        self._static: dict[str, list] = {}  # sonar frames per robot (one /tf_static message holds them all)
        self.tf_publishers: tuple = ()
        if self.tf_broadcast:
            self.pub_tf = self.create_publisher(tf.TFMessage, "/tf", tf.TF_QOS)
            self.pub_tf_static = self.create_publisher(tf.TFMessage, "/tf_static", tf.TF_STATIC_QOS)
            self.tf_publishers = (self.pub_tf, self.pub_tf_static)
        if self.map is None:
            self.create_subscription(OccupancyGrid, "map", self._on_map, LATCHED)
        self.host = None
        self.robot = None
        if bool(p["host_robots"]):
            self.host = RobotHost(self, self._add_robot)
        else:
            self.robot = MclRobot(self, "", self.config, initial_pose)
        src = p["map_yaml"] or "the 'map' topic"
        self.get_logger().info(
            f"mcl ready: map from {src}, {self.config.max_particles} particles max, "
            f"sensor_model={self.config.sensor_model}, "
            + ("hosting robots (add_robot)" if self.host is not None else f"seed={self.config.seed}")
        )

    def _add_robot(self, name: str, seed: int) -> MclRobot:
        return MclRobot(self, name, dataclasses.replace(self.config, seed=int(seed)))

    def robots(self) -> list[MclRobot]:
        """The hosted robots (the node's own one without host_robots)."""
        return [self.robot] if self.robot is not None else list(self.host.robots.values())

    def publish_sonar_frames(self, robot: MclRobot, transforms: list) -> None:
        """Publish every robot's sonar frames in one /tf_static message (tf2_ros's static broadcaster does)."""
        if not self.tf_broadcast:
            return
        if transforms:
            self._static[robot.name] = transforms
        else:
            self._static.pop(robot.name, None)
        self.pub_tf_static.publish(tf.tf_message(t for ts in self._static.values() for t in ts))

    def _on_map(self, msg: OccupancyGrid) -> None:
        try:
            new_map = conv.map_from_occupancy_grid(msg)
        except LocalizationError as exc:
            self.get_logger().error(f"{exc}; map ignored")
            return
        if self.map is not None and np.array_equal(new_map.occupied, self.map.occupied):
            return
        self.map = new_map
        for robot in self.robots():
            robot.map_changed()


main = main_wrapper(MclNode, name="mcl")
