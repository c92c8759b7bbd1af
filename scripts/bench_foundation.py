"""Benchmark of the ROS plumbing: recorder throughput and service-call latency (noisy: 2 shared cores).

Run: ``./haql exec python scripts/bench_foundation.py [--messages 20000] [--calls 300]``.

1. Recorder: a publisher in this process floods N ``haql_msgs/SonarArray`` messages (reliable,
   keep all) to ``ros2 run haql_ros recorder`` in another process; prints the messages recorded
   and the recorder's intake rate (messages / span of their log times).
2. Service calls to a node in another process (tests/foundation/helpers/echo_node.py):
   ``haql_ros.service.call_service`` (spin_once until done) vs ``rclpy.spin_until_future_complete``.
"""

import argparse
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import rclpy
from haql_msgs.msg import SonarArray
from haql_msgs.srv import ExecuteAction
from mcap.reader import make_reader
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor

from haql_ros.domain import claim_domain_id
from haql_ros.graph import wait_for_subscribers
from haql_ros.qos import LOSSLESS
from haql_ros.service import call_service, wait_for_service

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=20000)
    ap.add_argument("--calls", type=int, default=300)
    args = ap.parse_args()
    lease = claim_domain_id()
    env = dict(__import__("os").environ, ROS_DOMAIN_ID=str(lease.domain_id))
    ctx = Context()
    rclpy.init(context=ctx, domain_id=lease.domain_id)
    node = rclpy.create_node("bench", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    procs = []
    try:
        out = Path(tempfile.mkdtemp()) / "bench.mcap"
        rec = subprocess.Popen(
            [
                "haql-ros2-run",
                "haql_ros",
                "recorder",
                "--ros-args",
                "-p",
                f"output:={out}",
                "-p",
                "topics:=[/bench/sonar]",
            ],
            env=env,
            stderr=open(out.with_suffix(".log"), "w"),
        )
        procs.append(rec)
        pub = node.create_publisher(SonarArray, "/bench/sonar", LOSSLESS)
        wait_for_subscribers(pub, ex, 1, timeout_sec=30)
        msg = SonarArray(ranges=[1.0] * 8, beam_angles=[0.5] * 8, cone_width=0.5, min_range=0.1, max_range=5.0)
        t0 = time.perf_counter()
        for _ in range(args.messages):
            pub.publish(msg)
        pub_s = time.perf_counter() - t0
        pub.wait_for_all_acked(Duration(seconds=60))
        rec.send_signal(signal.SIGINT)
        rec.wait(timeout=60)
        with open(out, "rb") as fh:
            st = make_reader(fh).get_summary().statistics
        span = (st.message_end_time - st.message_start_time) / 1e9
        print(
            f"recorder: {st.message_count}/{args.messages} SonarArray recorded, intake "
            f"{st.message_count / span:,.0f} msgs/s (publisher loop {args.messages / pub_s:,.0f} msgs/s)"
        )

        echo = subprocess.Popen([sys.executable, str(ROOT / "tests/foundation/helpers/echo_node.py")], env=env)
        procs.append(echo)
        client = node.create_client(ExecuteAction, "/echo/execute_action")
        wait_for_service(client, ex, 30)
        req = ExecuteAction.Request(action=0)
        for _ in range(20):
            call_service(client, req, ex)
        fast = []
        for _ in range(args.calls):
            t = time.perf_counter()
            call_service(client, req, ex)
            fast.append(time.perf_counter() - t)
        slow = []
        for _ in range(args.calls // 3):
            t = time.perf_counter()
            fut = client.call_async(req)
            ex.spin_until_future_complete(fut, timeout_sec=10)
            slow.append(time.perf_counter() - t)
        print(
            f"service call (median of {len(fast)}): call_service {statistics.median(fast) * 1e3:.2f} ms, "
            f"executor.spin_until_future_complete {statistics.median(slow) * 1e3:.2f} ms ({len(slow)} calls)"
        )
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                p.wait(timeout=20)
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        lease.release()
    return 0


if __name__ == "__main__":
    sys.exit(main())
