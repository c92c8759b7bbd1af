"""Transport floor of the multi-robot graph: N robots per process, K sessions in flight, nodes that compute nothing.

Run: ``./haql exec python scripts/bench_graph_floor_multi.py --robots 8 --k 8 [--recorder] [--busy-learner S]
[--busy-sim S] [--busy-mcl S]``.

The lockstep protocol of ``haql-launch --concurrency K`` with the real message types and QoS: a ``sim`` stand-in
hosting N robots (``rNN/execute_action`` answers with a fresh stamp after publishing ``rNN/sonar``, ``rNN/odom``,
``rNN/ground_truth`` and one ``/tf``), an ``mcl`` stand-in pairing odom and sonar per robot and publishing
``rNN/mcl_pose`` and ``/tf``, and this process as the learner: K threads, each running sessions against its robot
(call, wait for the pose of the answered stamp, publish ``rNN/learning_step``) while the main thread spins, as
:mod:`haql_learner.nodes.learner_node` does. ``--busy-*`` add that many seconds of busy Python per action to a
stand-in (the real nodes' computation, to see what the transport leaves of two cores); ``--recorder`` adds ``ros2
run haql_ros recorder`` on every topic; ``--executor events`` uses rclpy's experimental EventsExecutor (it
busy-waits and starves the session threads here: see README, "The whole experiment through the node graph").
Prints actions/s and the CPU per action of each process.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
import time

import rclpy
from geometry_msgs.msg import PoseWithCovarianceStamped
from haql_msgs.msg import LearningStep, SonarArray
from haql_msgs.srv import ExecuteAction
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from tf2_msgs.msg import TFMessage

from haql_ros.domain import claim_domain_id
from haql_ros.qos import LOSSLESS, RELIABLE


def make_executor(kind, context=None):
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    return SingleThreadedExecutor()


class NullSimulator(Node):
    def __init__(self, robots):
        super().__init__("simulator")
        self.t = {}
        self.pubs = {}
        self.tf = self.create_publisher(TFMessage, "/tf", RELIABLE)
        for r in robots:
            self.t[r] = 0
            self.pubs[r] = [
                self.create_publisher(t, f"{r}/{n}", RELIABLE)
                for t, n in ((SonarArray, "sonar"), (Odometry, "odom"), (Odometry, "ground_truth"))
            ]
            self.create_service(ExecuteAction, f"{r}/execute_action", lambda q, s, r=r: self._on_execute(r, q, s))

    def _on_execute(self, r, request, response):
        b = float(os.environ.get("BUSY_SIM", "0"))
        t_end = time.perf_counter() + b
        while time.perf_counter() < t_end:
            pass
        self.t[r] += 100_000_000
        stamp = response.stamp
        stamp.sec, stamp.nanosec = divmod(self.t[r], 1_000_000_000)
        sonar, odom, truth = SonarArray(), Odometry(), Odometry()
        sonar.header.stamp = odom.header.stamp = truth.header.stamp = stamp
        sonar.ranges = sonar.beam_angles = sonar.mount_x = sonar.mount_y = [1.0] * 8
        for pub, msg in zip(self.pubs[r], (sonar, odom, truth)):
            pub.publish(msg)
        self.tf.publish(TFMessage())
        response.success = True
        return response


class NullLocalization(Node):
    def __init__(self, robots):
        super().__init__("mcl")
        self.tf = self.create_publisher(TFMessage, "/tf", RELIABLE)
        self.state = {}
        for r in robots:
            st = {
                "odom": set(),
                "sonar": set(),
                "pub": self.create_publisher(PoseWithCovarianceStamped, f"{r}/mcl_pose", RELIABLE),
            }
            self.state[r] = st
            self.create_subscription(Odometry, f"{r}/odom", lambda m, st=st: self._on(m, st, "odom", "sonar"), RELIABLE)
            self.create_subscription(
                SonarArray, f"{r}/sonar", lambda m, st=st: self._on(m, st, "sonar", "odom"), RELIABLE
            )

    def _on(self, msg, st, mine, other):
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        if key in st[other]:
            b = float(os.environ.get("BUSY_MCL", "0"))
            t_end = time.perf_counter() + b
            while time.perf_counter() < t_end:
                pass
            st[other].discard(key)
            out = PoseWithCovarianceStamped()
            out.header.stamp = msg.header.stamp
            st["pub"].publish(out)
            self.tf.publish(TFMessage())
        else:
            st[mine].add(key)


def _serve(role, robots, kind):
    rclpy.init()
    node = NullSimulator(robots) if role == "sim" else NullLocalization(robots)
    ex = make_executor(kind)
    ex.add_node(node)
    try:
        ex.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    return 0


def _drive(robots, k, actions, kind):
    node = rclpy.create_node("learner")
    ex = make_executor(kind)
    ex.add_node(node)
    lock = threading.Lock()
    poses = {r: {} for r in robots}
    cond = threading.Condition()

    def on_pose(m, r):
        with cond:
            poses[r][(m.header.stamp.sec, m.header.stamp.nanosec)] = 1
            cond.notify_all()

    clients = {}
    pubs = {}
    for r in robots:
        node.create_subscription(PoseWithCovarianceStamped, f"{r}/mcl_pose", lambda m, r=r: on_pose(m, r), RELIABLE)
        clients[r] = node.create_client(ExecuteAction, f"{r}/execute_action")
        pubs[r] = node.create_publisher(LearningStep, f"{r}/learning_step", LOSSLESS)
    spin_thread = threading.Thread(target=ex.spin, daemon=True)
    spin_thread.start()
    for r in robots:
        clients[r].wait_for_service(timeout_sec=30)
    while any(node.count_publishers(f"{r}/mcl_pose") < 1 for r in robots):
        time.sleep(0.1)
    time.sleep(1.0)
    done = [0]
    queue = list(robots)
    per = actions // len(robots)

    def session():
        while True:
            with lock:
                if not queue:
                    return
                r = queue.pop(0)
            for i in range(per):
                ev = threading.Event()
                fut = clients[r].call_async(ExecuteAction.Request(action=0))
                fut.add_done_callback(lambda f, ev=ev: ev.set())
                ev.wait(30)
                res = fut.result()
                key = (res.stamp.sec, res.stamp.nanosec)
                with cond:
                    while key not in poses[r]:
                        cond.wait(30)
                    del poses[r][key]
                busy = float(os.environ.get("BUSY", "0"))
                if busy:
                    t_end = time.perf_counter() + busy
                    while time.perf_counter() < t_end:
                        pass
                pubs[r].publish(LearningStep(step=i))
                with lock:
                    done[0] += 1

    t0 = time.perf_counter()
    threads = [threading.Thread(target=session) for _ in range(k)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    dt = time.perf_counter() - t0
    return done[0] / dt


def cpu_of(pid):
    with open(f"/proc/{pid}/stat") as f:
        parts = f.read().rsplit(")", 1)[1].split()
    return (int(parts[11]) + int(parts[12])) / os.sysconf("SC_CLK_TCK")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--robots", type=int, default=8)
    ap.add_argument("--k", type=int, default=8)
    ap.add_argument("--actions", type=int, default=4000)
    ap.add_argument("--executor", default="single", choices=("single", "events"))
    ap.add_argument("--recorder", action="store_true", help="also record every topic (haql_ros recorder)")
    ap.add_argument("--busy-learner", type=float, default=0.0, help="s of busy Python per action in the learner")
    ap.add_argument("--busy-sim", type=float, default=0.0, help="s of busy Python per action in the simulator")
    ap.add_argument("--busy-mcl", type=float, default=0.0, help="s of busy Python per action in the localization")
    ap.add_argument("--role")
    a = ap.parse_args()
    robots = [f"r{i:02d}" for i in range(a.robots)]
    os.environ.update(BUSY=str(a.busy_learner), BUSY_SIM=str(a.busy_sim), BUSY_MCL=str(a.busy_mcl))
    if a.role:
        return _serve(a.role, robots, a.executor)
    lease = claim_domain_id()
    os.environ["ROS_DOMAIN_ID"] = str(lease.domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    busy = ["--busy-sim", str(a.busy_sim), "--busy-mcl", str(a.busy_mcl)]
    procs = [
        subprocess.Popen(
            [sys.executable, __file__, "--role", r, "--robots", str(a.robots), "--executor", a.executor, *busy]
        )
        for r in ("sim", "mcl")
    ]
    if a.recorder:
        import tempfile

        procs.append(
            subprocess.Popen(
                ["haql-ros2-run", "haql_ros", "recorder", "--ros-args", "-p", f"output:={tempfile.mkdtemp()}/f.mcap"],
                stderr=subprocess.DEVNULL,
            )
        )
        time.sleep(4)
    rclpy.init()
    c0 = [0.0, 0.0]
    try:
        time.sleep(1.0)
        c0 = [cpu_of(p.pid) for p in procs]
        me0 = time.process_time()
        rate = _drive(robots, a.k, a.actions, a.executor)
        c1 = [cpu_of(p.pid) for p in procs]
        me1 = time.process_time()
        n = a.actions
        print(
            f"robots={a.robots} k={a.k} executor={a.executor} recorder={a.recorder} busy learner/sim/mcl="
            f"{a.busy_learner:g}/{a.busy_sim:g}/{a.busy_mcl:g} s: {rate:.0f} actions/s; CPU ms per action: sim "
            f"{(c1[0] - c0[0]) / n * 1e3:.2f}, mcl {(c1[1] - c0[1]) / n * 1e3:.2f}, learner "
            f"{(me1 - me0) / n * 1e3:.2f} (start-up included)",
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


if __name__ == "__main__":
    main()
