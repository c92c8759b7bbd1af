"""Transport floor of the lockstep protocol: the graph's actions/s when the nodes compute nothing.

Run: ``./haql exec python scripts/bench_graph_floor.py [--actions 3000] [--recorder]``.

Three rclpy processes run the protocol of ARCHITECTURE.md with the real message types and QoS but without
any simulation, filtering or learning:

* ``sim`` stand-in: answers ``execute_action`` (haql_msgs/ExecuteAction) and publishes ``clock``, ``sonar``
  (haql_msgs/SonarArray, 8 beams), ``odom`` and ``ground_truth`` (nav_msgs/Odometry) with the answered stamp;
* ``mcl`` stand-in: pairs ``odom`` and ``sonar`` by stamp and publishes ``mcl_pose``
  (geometry_msgs/PoseWithCovarianceStamped) with that stamp;
* this process (learner stand-in): calls ``execute_action`` and waits for the ``mcl_pose`` of the answered
  stamp, as ``haql_learner.nodes.learner_node.GraphEnvironment.step`` does; publishes ``learning_step``.

``--recorder`` adds ``ros2 run haql_ros recorder`` on every topic. The rate is an upper bound for any
rclpy implementation of the graph on this machine: the real nodes do the same messaging plus their work.
It is printed next to the in-process driver's rate (``haql-robot-bench``'s first half) and their ratio.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import rclpy
from geometry_msgs.msg import PoseWithCovarianceStamped
from haql_msgs.msg import LearningStep, SonarArray
from haql_msgs.srv import ExecuteAction
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from haql_ros.domain import claim_domain_id
from haql_ros.graph import wait_for_publishers
from haql_ros.qos import LOSSLESS, RELIABLE
from haql_ros.service import ServiceCaller


class NullSimulator(Node):
    """execute_action: publish one action's messages with a fresh stamp, answer it; nothing simulated."""

    def __init__(self):
        super().__init__("simulator")
        self.t_ns = 0
        self.pubs = [
            self.create_publisher(t, n, RELIABLE)
            for t, n in ((Clock, "clock"), (SonarArray, "sonar"), (Odometry, "odom"), (Odometry, "ground_truth"))
        ]
        self.create_service(ExecuteAction, "execute_action", self._on_execute)

    def _on_execute(self, request, response):
        self.t_ns += 100_000_000
        stamp = response.stamp
        stamp.sec, stamp.nanosec = divmod(self.t_ns, 1_000_000_000)
        clock, sonar, odom, truth = Clock(), SonarArray(), Odometry(), Odometry()
        clock.clock = stamp
        sonar.header.stamp = odom.header.stamp = truth.header.stamp = stamp
        sonar.ranges = sonar.beam_angles = sonar.mount_x = sonar.mount_y = [1.0] * 8
        for pub, msg in zip(self.pubs, (clock, sonar, odom, truth)):
            pub.publish(msg)
        response.success = True
        return response


class NullLocalization(Node):
    """Pair odom and sonar by stamp, publish mcl_pose with it; nothing filtered."""

    def __init__(self):
        super().__init__("mcl")
        self.odom, self.sonar = set(), set()
        self.pub = self.create_publisher(PoseWithCovarianceStamped, "mcl_pose", RELIABLE)
        self.create_subscription(Odometry, "odom", lambda m: self._on(m, self.odom), RELIABLE)
        self.create_subscription(SonarArray, "sonar", lambda m: self._on(m, self.sonar), RELIABLE)

    def _on(self, msg, mine):
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        other = self.sonar if mine is self.odom else self.odom
        if key in other:
            other.discard(key)
            out = PoseWithCovarianceStamped()
            out.header.stamp = msg.header.stamp
            self.pub.publish(out)
        else:
            mine.add(key)


def _serve(role: str) -> int:
    rclpy.init()
    node = NullSimulator() if role == "sim" else NullLocalization()
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    try:
        ex.spin()
    except (KeyboardInterrupt, ExternalShutdownException):  # SIGINT from the driver
        pass
    return 0


def _drive(actions: int) -> float:
    """Learner stand-in: ``actions`` lockstep actions; returns actions/s (the first 100 are warm-up)."""
    node = rclpy.create_node("learner")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    poses = set()
    sub = node.create_subscription(
        PoseWithCovarianceStamped,
        "mcl_pose",
        lambda m: poses.add((m.header.stamp.sec, m.header.stamp.nanosec)),
        RELIABLE,
    )
    pub_step = node.create_publisher(LearningStep, "learning_step", LOSSLESS)
    execute = ServiceCaller(node, ExecuteAction, "execute_action", ex, 30.0)
    execute.wait_ready()
    wait_for_publishers(sub, ex, 1, 30.0)
    t0 = 0.0
    for i in range(actions + 100):
        if i == 100:
            t0 = time.perf_counter()
        res = execute(ExecuteAction.Request(action=0))
        key = (res.stamp.sec, res.stamp.nanosec)
        while key not in poses:
            ex.spin_once(timeout_sec=1.0)
        poses.discard(key)
        pub_step.publish(LearningStep(step=i))
    rate = actions / (time.perf_counter() - t0)
    node.destroy_node()
    return rate


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--actions", type=int, default=3000)
    ap.add_argument("--recorder", action="store_true", help="also record every topic (haql_ros recorder)")
    ap.add_argument("--role", choices=("sim", "mcl"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.role:
        return _serve(args.role)
    lease = claim_domain_id()
    os.environ["ROS_DOMAIN_ID"] = str(lease.domain_id)
    procs = [subprocess.Popen([sys.executable, __file__, "--role", r]) for r in ("sim", "mcl")]
    tmp = Path(tempfile.mkdtemp(prefix="haql_floor_"))
    if args.recorder:
        procs.append(
            subprocess.Popen(
                ["haql-ros2-run", "haql_ros", "recorder", "--ros-args", "-p", f"output:={tmp / 'floor.mcap'}"],
                stderr=open(tmp / "recorder.log", "w"),
            )
        )
    rclpy.init()
    try:
        if args.recorder:
            time.sleep(3.0)  # let the recorder discover the topics
        rate = _drive(args.actions)
        print(
            f"transport floor ({'with' if args.recorder else 'without'} recorder): {args.actions} actions, "
            f"{rate:.0f} actions/s ({1e3 / rate:.2f} ms per action)",
            flush=True,
        )
    finally:
        rclpy.try_shutdown()
        for p in procs:
            p.send_signal(signal.SIGINT)
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
        lease.release()
    from haql_learner.cli.bench import in_process_median
    from haql_learner.core.state import GEOMETRY_PARAMETERS

    geometry = {k: v for k, (v, _) in GEOMETRY_PARAMETERS.items()}
    mine = in_process_median(3, "q", 3, 1500, 0, 10000, "", geometry)
    print(
        f"in-process driver (haql-robot-bench --arena paper, first half; median of 3 runs): "
        f"{mine['actions_per_s']:.0f} actions/s; ceiling of the graph/in-process ratio with rclpy here: "
        f"{rate / mine['actions_per_s']:.3f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
