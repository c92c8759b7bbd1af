"""Helper node for the cross-process tests, written with the shared main() pattern.

- republishes every ``haql_msgs/SonarArray`` from ``/echo/in`` on ``/echo/out``;
- ``/echo/execute_action`` (haql_msgs/ExecuteAction): counts steps, ``bumped`` = action is BACK,
  stamp = the step number in seconds; unknown action codes -> success false with a message;
- ``/echo/reset`` (haql_msgs/ResetRobot): resets the step count, echoes the given pose.
"""

from builtin_interfaces.msg import Time
from haql_msgs.msg import SonarArray
from haql_msgs.srv import ExecuteAction, ResetRobot
from rclpy.node import Node

from haql_ros.node_main import main_wrapper
from haql_ros.qos import LOSSLESS


class EchoNode(Node):
    def __init__(self):
        super().__init__("echo")
        self.step = 0
        self.pub = self.create_publisher(SonarArray, "/echo/out", LOSSLESS)
        self.sub = self.create_subscription(SonarArray, "/echo/in", self.pub.publish, LOSSLESS)
        self.create_service(ExecuteAction, "/echo/execute_action", self.on_execute)
        self.create_service(ResetRobot, "/echo/reset", self.on_reset)

    def on_execute(self, req, res):
        if req.action > ExecuteAction.Request.TURN_RIGHT:
            res.success, res.message = False, f"unknown action code {req.action}"
            return res
        self.step += 1
        res.success = True
        res.bumped = req.action == ExecuteAction.Request.BACK
        res.step = self.step
        res.stamp = Time(sec=self.step, nanosec=req.action)
        return res

    def on_reset(self, req, res):
        self.step = 0
        res.success, res.pose = True, req.pose
        return res


main = main_wrapper(EchoNode, name="echo")

if __name__ == "__main__":
    main()
