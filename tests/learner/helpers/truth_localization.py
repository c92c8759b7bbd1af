"""Test stand-in for the mcl node: republishes ground_truth as mcl_pose (same stamp), perfect localization.

Offers the ``reinitialize_global_localization`` (std_srvs/Empty) service as a no-op, like the learner expects of mcl.
Used by the graph tests to compare the node graph with the in-process driver's ``localization="truth"``.
"""

import sys

import rclpy
from geometry_msgs.msg import PoseWithCovarianceStamped
from haql_ros.node_main import run_node
from haql_ros.qos import LOSSLESS, RELIABLE
from nav_msgs.msg import Odometry
from rclpy.node import Node
from std_srvs.srv import Empty


class TruthLocalization(Node):
    def __init__(self):
        super().__init__("mcl")
        self.pub = self.create_publisher(PoseWithCovarianceStamped, "mcl_pose", LOSSLESS)
        self.create_subscription(Odometry, "ground_truth", self._on_truth, RELIABLE)
        self.create_service(Empty, "reinitialize_global_localization", lambda req, res: res)

    def _on_truth(self, msg):
        out = PoseWithCovarianceStamped()
        out.header = msg.header
        out.pose.pose = msg.pose.pose
        self.pub.publish(out)


if __name__ == "__main__":
    _ = rclpy
    sys.exit(run_node(TruthLocalization, name="truth_localization"))
