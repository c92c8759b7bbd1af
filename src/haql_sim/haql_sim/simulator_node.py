"""ROS 2 node ``simulator``: a thin wrapper around :class:`haql_sim.core.Simulator`.

Services ``execute_action`` (haql_msgs/srv/ExecuteAction), ``reset`` (haql_msgs/srv/ResetRobot) and ``republish``
(std_srvs/Trigger: the last sensor data again, same stamp, nothing simulated or drawn); topics
``sonar``, ``odom``, ``ground_truth``, ``clock`` (all messages of one action carry the stamp that
``execute_action`` returns), ``map`` (transient local) and ``/tf`` (``odom -> base_link`` from the odometry,
``map -> base_link_truth`` from the ground truth, same stamp; :mod:`haql_ros.tf`). Parameters = the fields of
:class:`haql_sim.core.SimConfig` plus ``host_robots`` and ``wait_for_subscribers`` (:mod:`haql_ros.robots`).

With ``host_robots:=true`` the node hosts many independent worlds (:class:`SimRobot`), each added with
``add_robot`` (name, seed) and living under its namespace: ``<name>/sonar``, ``<name>/execute_action``, frames
``<name>/odom``, ``<name>/base_link``; ``map`` and ``/tf`` are shared and there is no ``clock`` (every world has
its own time). Reference: ``src/haql_sim/README.md``.
"""

from __future__ import annotations

import dataclasses

from haql_ros.node_main import UsageError, main_wrapper
from haql_core.params import params_from_dataclass
from haql_ros.params import ConfigNode, declare_config
from haql_ros.qos import LATCHED, RELIABLE
from haql_ros import tf
from haql_ros.robots import HOST_PARAMETERS, RobotHost, RobotPort, frame, offer_when_matched
from nav_msgs.msg import OccupancyGrid, Odometry
from rcl_interfaces.msg import SetParametersResult
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from haql_msgs.msg import SonarArray
from haql_msgs.srv import ExecuteAction, ResetRobot

from . import conversions as conv
from .core import ActionResult, SimConfig, SimError, Simulator, config_from_dict

__all__ = ["SimRobot", "SimulatorNode", "main"]

README = "src/haql_sim/README.md"


class SimRobot:
    """One simulated robot of the node: its world (:class:`Simulator`), topics and services under its namespace."""

    def __init__(self, node: "SimulatorNode", name: str, config: SimConfig, wait_for_subscribers: int = 0):
        """Build the world (SimError on a bad config) and the robot's entities; services once subscribed."""
        self.node = node
        self.sim = Simulator(config)
        self.port = port = RobotPort(node, name)
        self.frames = {f: frame(port.prefix, f) for f in (conv.ODOM_FRAME, conv.BASE_FRAME, tf.TRUTH_FRAME)}
        self.pub_sonar = port.publisher(SonarArray, "sonar", RELIABLE)
        self.pub_odom = port.publisher(Odometry, "odom", RELIABLE)
        self.pub_truth = port.publisher(Odometry, "ground_truth", RELIABLE)
        # The start-up pose is drawn (so the reset sequence equals the in-process driver's) but not published:
        # sensor data goes out only in answer to execute_action, reset and republish (the lockstep protocol).
        # A start-up pair that reached mcl late would otherwise be filtered before the first reset's pair
        # without the global re-initialisation between them.
        self.first = self._last = self.sim.reset()

        def offer() -> None:
            port.service(ExecuteAction, "execute_action", self._on_execute)
            port.service(ResetRobot, "reset", self._on_reset)
            port.service(Trigger, "republish", self._on_republish)

        offer_when_matched(node, port, wait_for_subscribers, offer, also=(node.pub_tf,))

    # ------------------------------------------------------------------------------------ services
    def _on_execute(self, request, response):
        try:
            result = self.sim.execute(request.action)
        except SimError as exc:
            response.success, response.message = False, str(exc)
            return response
        stamp = self._publish(result)
        response.success = True
        response.bumped = result.bumped
        response.step = result.step
        response.stamp = stamp
        response.true_pose = conv.pose2d_to_msg(result.true_pose)
        return response

    def _on_reset(self, request, response):
        try:
            pose = None if request.random_pose else conv.pose2d_from_msg(request.pose)
            result = self.sim.reset(pose)
        except SimError as exc:
            response.success, response.message = False, str(exc)
            return response
        response.stamp = self._publish(result)
        response.success = True
        response.pose = conv.pose2d_to_msg(result.true_pose)
        return response

    def _on_republish(self, request, response):
        """Publish the last sensor data again (same stamp and values; no simulation, no random draw)."""
        stamp = self._publish(self._last)
        response.success = True
        response.message = f"republished stamp {conv.stamp_to_ns(stamp)} ns"
        return response

    def _publish(self, result: ActionResult):
        """Publish (clock,) sonar, odom, ground truth and TF of one action with one stamp; return the stamp."""
        self._last = result
        stamp = conv.stamp_from_ns(result.time_ns)
        sim, node, f = self.sim, self.node, self.frames
        if node.pub_clock is not None:
            node.pub_clock.publish(conv.clock_msg(stamp))
        self.pub_sonar.publish(
            conv.sonar_msg(
                result.ranges,
                sim.sonar_mounts,
                sim.sonar_cone_width,
                sim.sonar_min_range,
                sim.sonar_max_range,
                stamp,
                f[conv.BASE_FRAME],
            )
        )
        self.pub_odom.publish(
            conv.odometry_msg(
                result.odom_pose, stamp, f[conv.ODOM_FRAME], result.odom_covariance, child=f[conv.BASE_FRAME]
            )
        )
        self.pub_truth.publish(conv.odometry_msg(result.true_pose, stamp, conv.MAP_FRAME, child=f[conv.BASE_FRAME]))
        node.pub_tf.publish(
            tf.tf_message(
                [
                    tf.transform(
                        f[conv.ODOM_FRAME],
                        f[conv.BASE_FRAME],
                        (result.odom_pose.x, result.odom_pose.y, result.odom_pose.theta),
                        stamp,
                    ),
                    tf.transform(
                        tf.MAP_FRAME,
                        f[tf.TRUTH_FRAME],
                        (result.true_pose.x, result.true_pose.y, result.true_pose.theta),
                        stamp,
                    ),
                ]
            )
        )
        return stamp

    def close(self) -> None:
        """Deliver the last messages, destroy the entities, release the pybullet client."""
        self.port.close()
        self.sim.close()


class SimulatorNode(ConfigNode):
    """The simulator node (see the module docstring)."""

    def __init__(self):
        super().__init__("simulator")
        self._fields = SimConfig.describe()
        values = declare_config(self, {**params_from_dataclass(SimConfig), **HOST_PARAMETERS}, readme=README)
        self._host = bool(values.pop("host_robots"))
        self._wait = int(values.pop("wait_for_subscribers"))
        # one clock per world: only a node with a single robot is the clock source (host mode: none)
        self.pub_clock = self.create_publisher(Clock, "clock", RELIABLE) if not self._host else None
        self.pub_map = self.create_publisher(OccupancyGrid, "map", LATCHED)
        self.pub_tf = self.create_publisher(tf.TFMessage, "/tf", tf.TF_QOS)
        try:
            self.config = config_from_dict(values)
            robot = SimRobot(self, "", self.config, self._wait) if not self._host else None
            sim = robot.sim if robot is not None else Simulator(self.config)  # host mode: checks config, map
        except SimError as exc:
            raise UsageError(str(exc)) from None
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.pub_map.publish(conv.occupancy_grid_msg(sim.map, conv.stamp_from_ns(robot.first.time_ns if robot else 0)))
        self.host = None
        self.robot = robot
        if robot is None:
            sim.close()
            self.host = RobotHost(self, self._add_robot)
        self.get_logger().info(
            f"simulator ready: backend={self.config.backend} map={sim.map.source} "
            + ("hosting robots (add_robot)" if self._host else f"seed={self.config.seed}")
        )

    def _add_robot(self, name: str, seed: int) -> SimRobot:
        try:
            return SimRobot(self, name, dataclasses.replace(self.config, seed=int(seed)), self._wait)
        except SimError as exc:
            raise ValueError(str(exc)) from None

    def robots(self) -> list[SimRobot]:
        """The hosted robots (the node's own one without host_robots)."""
        return [self.robot] if self.robot is not None else list(self.host.robots.values())

    # ------------------------------------------------------------------------------------ callbacks
    def _on_set_parameters(self, params) -> SetParametersResult:
        changes = {p.name: p.value for p in params if p.name in self._fields}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            new = config_from_dict({**dataclasses.asdict(self.config), **changes})
            for robot in self.robots():
                robot.sim.reconfigure(dataclasses.replace(new, seed=robot.sim.config.seed))
        except (SimError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.config = new
        return SetParametersResult(successful=True)

    def on_shutdown(self) -> None:
        """Release the pybullet clients (called by haql_ros.node_main.run_node)."""
        for robot in self.robots():
            robot.sim.close()


main = main_wrapper(SimulatorNode, name="simulator")


if __name__ == "__main__":
    main()
