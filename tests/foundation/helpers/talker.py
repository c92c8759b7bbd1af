"""Helper publisher: ``talker.py COUNT [RATE]`` publishes COUNT messages on every msggen stream.

Waits until every publisher is matched (``--subscribers`` each, default 1), publishes the
deterministic messages of tests/foundation/msggen.py (paced at RATE messages/s per topic when
given), waits until all are acknowledged, then exits 0.
"""

import argparse
import sys
import time
from pathlib import Path

import rclpy
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import msggen  # noqa: E402

from haql_ros.graph import wait_for_subscribers  # noqa: E402


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("count", type=int)
    parser.add_argument("rate", type=float, nargs="?", default=0.0)
    parser.add_argument("--subscribers", type=int, default=1)
    args = parser.parse_args(rclpy.utilities.remove_ros_args(sys.argv)[1:])
    rclpy.init()
    node = rclpy.create_node("talker")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        pubs = {}
        for topic, (factory, _, qos) in msggen.STREAMS.items():
            pubs[topic] = node.create_publisher(type(factory(0)), topic, qos)
        for pub in pubs.values():
            wait_for_subscribers(pub, executor, args.subscribers, timeout_sec=30.0)
        print("talker: matched", flush=True)
        t0 = time.monotonic()
        for i in range(args.count):
            for topic, pub in pubs.items():
                pub.publish(msggen.message(topic, i))
            if args.rate > 0:
                while time.monotonic() < t0 + (i + 1) / args.rate:
                    executor.spin_once(timeout_sec=max(0.0, t0 + (i + 1) / args.rate - time.monotonic()))
        for topic, pub in pubs.items():
            if not pub.wait_for_all_acked(Duration(seconds=30)):
                print(f"talker: error: {topic} not acknowledged", file=sys.stderr, flush=True)
                return 1
        print(f"talker: published and acknowledged {args.count} messages on {len(pubs)} topics", flush=True)
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
