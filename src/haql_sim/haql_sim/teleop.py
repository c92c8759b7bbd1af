"""Drive the simulator by hand with the four macro-actions.

``teleop`` (in-process core) or ``teleop --ros`` (calls the ``execute_action``/``reset`` services of a
running ``simulator`` node). Keys, one per line: ``w`` ahead, ``s`` back, ``a`` turn left, ``d`` turn right,
``r`` random reset, ``q`` quit.
"""

from __future__ import annotations

import argparse
import sys
from haql_core.cli_errors import cli_main

KEYS = {"w": 0, "s": 1, "a": 2, "d": 3}


def _core_loop(args) -> int:
    from .core import SimConfig, SimError, Simulator

    try:
        sim = Simulator(SimConfig(map_yaml=args.map or "", backend=args.backend, seed=args.seed))
    except SimError as exc:
        print(f"teleop: error: {exc}", file=sys.stderr)
        return 2
    with sim:
        r = sim.reset()
        _show(r.true_pose, r.odom_pose, r.ranges, False, r.time)
        for line in sys.stdin:
            key = line.strip().lower()[:1]
            if key == "q":
                break
            if key == "r":
                r = sim.reset()
            elif key in KEYS:
                r = sim.execute(KEYS[key])
            else:
                print("keys: w ahead, s back, a left, d right, r reset, q quit")
                continue
            _show(r.true_pose, r.odom_pose, r.ranges, r.bumped, r.time)
    return 0


def _show(true_pose, odom_pose, ranges, bumped, t) -> None:
    print(
        f"t={t:8.2f}s true=({true_pose.x:.2f}, {true_pose.y:.2f}, {true_pose.theta:+.2f}) "
        f"odom=({odom_pose.x:.2f}, {odom_pose.y:.2f}, {odom_pose.theta:+.2f}) "
        f"sonar=[{' '.join(f'{v:.2f}' for v in ranges)}]{' BUMPED' if bumped else ''}",
        flush=True,
    )


def _ros_loop(args) -> int:
    import rclpy
    from haql_ros.service import ServiceCaller, ServiceTimeout
    from rclpy.node import Node

    from haql_msgs.srv import ExecuteAction, ResetRobot

    rclpy.init()
    node = Node("haql_teleop")
    try:
        act = ServiceCaller(node, ExecuteAction, "execute_action")
        reset = ServiceCaller(node, ResetRobot, "reset", executor=act.executor)
        act.wait_ready(timeout_sec=10.0)
        for line in sys.stdin:
            key = line.strip().lower()[:1]
            if key == "q":
                break
            if key == "r":
                res = reset(ResetRobot.Request(random_pose=True))
                print(
                    f"reset: success={res.success} pose=({res.pose.x:.2f}, {res.pose.y:.2f}, {res.pose.theta:+.2f})"
                    f" {res.message}",
                    flush=True,
                )
            elif key in KEYS:
                res = act(ExecuteAction.Request(action=KEYS[key]))
                print(
                    f"step={res.step} bumped={res.bumped} stamp={res.stamp.sec}.{res.stamp.nanosec:09d} {res.message}",
                    flush=True,
                )
            else:
                print("keys: w ahead, s back, a left, d right, r reset, q quit")
    except ServiceTimeout as exc:
        print(f"teleop: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


@cli_main("teleop")
def main(argv=None) -> int:
    """Console script ``teleop``."""
    p = argparse.ArgumentParser(prog="teleop", description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--ros", action="store_true", help="drive a running simulator node through its services")
    p.add_argument("--map", default="", help="map yaml (in-process mode; default: the shipped arena)")
    p.add_argument("--backend", default="kinematic", choices=("kinematic", "dynamic"))
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    code = _ros_loop(args) if args.ros else _core_loop(args)
    sys.exit(code)


if __name__ == "__main__":
    main()
