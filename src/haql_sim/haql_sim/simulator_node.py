"""ROS 2 node ``simulator``: a thin wrapper around :class:`haql_sim.core.Simulator`.

Services ``execute_action`` (haql_msgs/srv/ExecuteAction), ``reset`` (haql_msgs/srv/ResetRobot) and ``republish``
(std_srvs/Trigger: the last sensor data again, same stamp, nothing simulated or drawn); topics
``sonar``, ``odom``, ``ground_truth``, ``clock`` (all messages of one action carry the stamp that
``execute_action`` returns), ``map`` (transient local) and ``/tf`` (``odom -> base_link`` from the odometry,
``map -> base_link_truth`` from the ground truth, same stamp; :mod:`haql_ros.tf`). Parameters = the fields of
:class:`haql_sim.core.SimConfig`. Reference: ``src/haql_sim/README.md``.
"""

from __future__ import annotations

import dataclasses

from haql_ros.node_main import UsageError, main_wrapper
from haql_ros.params import ConfigNode, declare_config
from haql_ros.qos import LATCHED, RELIABLE
from haql_ros import tf
from nav_msgs.msg import OccupancyGrid, Odometry
from rcl_interfaces.msg import SetParametersResult
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from haql_msgs.msg import SonarArray
from haql_msgs.srv import ExecuteAction, ResetRobot

from . import conversions as conv
from .core import ActionResult, SimConfig, SimError, Simulator, config_from_dict

__all__ = ["SimulatorNode", "main"]


class SimulatorNode(ConfigNode):
    """The simulator node (see the module docstring)."""

    def __init__(self):
        super().__init__("simulator")
        self._fields = SimConfig.describe()
        values = declare_config(self, SimConfig, readme="src/haql_sim/README.md")
        try:
            self.sim = Simulator(config_from_dict(values))
        except SimError as exc:
            raise UsageError(str(exc)) from None
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.pub_sonar = self.create_publisher(SonarArray, "sonar", RELIABLE)
        self.pub_odom = self.create_publisher(Odometry, "odom", RELIABLE)
        self.pub_truth = self.create_publisher(Odometry, "ground_truth", RELIABLE)
        self.pub_clock = self.create_publisher(Clock, "clock", RELIABLE)
        self.pub_map = self.create_publisher(OccupancyGrid, "map", LATCHED)
        self.pub_tf = self.create_publisher(tf.TFMessage, "/tf", tf.TF_QOS)
        self.create_service(ExecuteAction, "execute_action", self._on_execute)
        self.create_service(ResetRobot, "reset", self._on_reset)
        self.create_service(Trigger, "republish", self._on_republish)
        # The start-up pose is drawn (so the reset sequence equals the in-process driver's) but not published:
        # sensor data goes out only in answer to execute_action, reset and republish (the lockstep protocol).
        # A start-up pair that reached mcl late would otherwise be filtered before the first reset's pair
        # without the global re-initialisation between them.
        first = self.sim.reset()
        self._last = first
        self.pub_map.publish(conv.occupancy_grid_msg(self.sim.map, conv.stamp_from_ns(first.time_ns)))
        self.get_logger().info(
            f"simulator ready: backend={self.sim.config.backend} map={self.sim.map.source} seed={self.sim.config.seed}"
        )

    # ------------------------------------------------------------------------------------ callbacks
    def _on_set_parameters(self, params) -> SetParametersResult:
        changes = {p.name: p.value for p in params if p.name in self._fields}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            new = config_from_dict({**dataclasses.asdict(self.sim.config), **changes})
            self.sim.reconfigure(new)
        except (SimError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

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

    # ------------------------------------------------------------------------------------- helpers
    def _publish(self, result: ActionResult):
        """Publish clock, sonar, odom and ground truth of one action with one stamp; return the stamp."""
        self._last = result
        stamp = conv.stamp_from_ns(result.time_ns)
        sim = self.sim
        self.pub_clock.publish(conv.clock_msg(stamp))
        self.pub_sonar.publish(
            conv.sonar_msg(
                result.ranges, sim.sonar_mounts, sim.sonar_cone_width, sim.sonar_min_range, sim.sonar_max_range, stamp
            )
        )
        self.pub_odom.publish(conv.odometry_msg(result.odom_pose, stamp, conv.ODOM_FRAME, result.odom_covariance))
        self.pub_truth.publish(conv.odometry_msg(result.true_pose, stamp, conv.MAP_FRAME))
        self.pub_tf.publish(
            tf.tf_message(
                [
                    tf.transform(
                        tf.ODOM_FRAME,
                        tf.BASE_FRAME,
                        (result.odom_pose.x, result.odom_pose.y, result.odom_pose.theta),
                        stamp,
                    ),
                    tf.transform(
                        tf.MAP_FRAME,
                        tf.TRUTH_FRAME,
                        (result.true_pose.x, result.true_pose.y, result.true_pose.theta),
                        stamp,
                    ),
                ]
            )
        )
        return stamp

    def on_shutdown(self) -> None:
        """Release the pybullet client (called by haql_ros.node_main.run_node)."""
        self.sim.close()


main = main_wrapper(SimulatorNode, name="simulator")


if __name__ == "__main__":
    main()
