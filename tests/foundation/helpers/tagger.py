"""Helper publisher: ``tagger.py TAG`` publishes ``TAG <i>`` on /isolation/chatter at ~100 Hz until stopped."""

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from std_msgs.msg import String


def main():
    tag = rclpy.utilities.remove_ros_args(sys.argv)[1]
    rclpy.init()
    node = rclpy.create_node("tagger")
    pub = node.create_publisher(String, "/isolation/chatter", 10)
    count = [0]

    def tick():
        pub.publish(String(data=f"{tag} {count[0]}"))
        count[0] += 1

    node.create_timer(0.01, tick)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
