"""``haql-sim-bench``: actions per second of the simulator core (both backends) and of the node.

Random macro-actions in the default arena, sonar included (every action senses). Prints one line per
configuration; ``--node`` also starts a ``simulator`` node process and measures ``execute_action`` round
trips per second from this (separate) process. Numbers are machine- and load-dependent.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np
from haql_core.cli_errors import cli_main

from .core import SimConfig, SimError, Simulator


def bench_core(backend: str, engine: str, actions: int, seed: int) -> dict:
    """Run ``actions`` random macro-actions; return actions/s, real-time factor and bump rate."""
    with Simulator(SimConfig(backend=backend, query_engine=engine, seed=seed)) as sim:
        sim.reset()
        for a in range(4):  # warm-up (numba compilation is cached, first calls still load it)
            sim.execute(a)
        acts = np.random.default_rng(seed).integers(0, 4, actions)
        t_sim0, bumps = sim.time, 0
        t0 = time.perf_counter()
        for a in acts:
            bumps += sim.execute(int(a)).bumped
        wall = time.perf_counter() - t0
        return {
            "backend": backend,
            "query_engine": engine,
            "actions": actions,
            "actions_per_s": actions / wall,
            "real_time_factor": (sim.time - t_sim0) / wall,
            "bump_rate": bumps / actions,
        }


def bench_node(actions: int, seed: int) -> dict:
    """Round trips per second of ``execute_action`` to a simulator node in another process."""
    import rclpy
    from haql_ros.domain import claim_domain_id
    from haql_ros.service import ServiceCaller
    from rclpy.node import Node

    from haql_msgs.srv import ExecuteAction

    with claim_domain_id() as lease:
        env = dict(os.environ, ROS_DOMAIN_ID=str(lease.domain_id))
        os.environ["ROS_DOMAIN_ID"] = str(lease.domain_id)
        proc = subprocess.Popen(
            [sys.executable, "-m", "haql_sim.simulator_node", "--ros-args", "-p", f"seed:={seed}"],
            env=env,
        )
        rclpy.init()
        node = Node("haql_sim_bench")
        try:
            call = ServiceCaller(node, ExecuteAction, "execute_action", timeout_sec=30.0)
            call.wait_ready(timeout_sec=60.0)
            acts = np.random.default_rng(seed).integers(0, 4, actions)
            for a in range(4):
                call(ExecuteAction.Request(action=a))
            t0 = time.perf_counter()
            for a in acts:
                res = call(ExecuteAction.Request(action=int(a)))
                if not res.success:
                    raise RuntimeError(res.message)
            wall = time.perf_counter() - t0
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
            proc.send_signal(2)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
    return {
        "backend": "kinematic",
        "query_engine": "boxes",
        "actions": actions,
        "node_round_trips_per_s": actions / wall,
    }


@cli_main("haql-sim-bench")
def main(argv=None) -> int:
    """Console script ``haql-sim-bench``."""
    p = argparse.ArgumentParser(
        prog="haql-sim-bench", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--actions", type=int, default=20000, help="actions per kinematic run (default 20000)")
    p.add_argument("--dynamic-actions", type=int, default=200, help="actions of the dynamic run (default 200)")
    p.add_argument("--node", action="store_true", help="also measure execute_action round trips through the node")
    p.add_argument("--node-actions", type=int, default=2000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print JSON lines instead of text")
    args = p.parse_args(argv)
    if min(args.actions, args.dynamic_actions, args.node_actions) < 1:
        print("haql-sim-bench: error: action counts must be >= 1", file=sys.stderr)
        return 2
    runs = [
        ("kinematic", "boxes", args.actions),
        ("kinematic", "pybullet", max(1, args.actions // 4)),
        ("dynamic", "boxes", args.dynamic_actions),
    ]
    try:
        results = [bench_core(b, e, n, args.seed) for b, e, n in runs]
        if args.node:
            results.append(bench_node(args.node_actions, args.seed))
    except SimError as exc:
        print(f"haql-sim-bench: error: {exc}", file=sys.stderr)
        return 2
    for r in results:
        if args.json:
            print(json.dumps(r))
        elif "node_round_trips_per_s" in r:
            print(f"node execute_action round trips  {r['node_round_trips_per_s']:9.0f} /s  ({r['actions']} calls)")
        else:
            print(
                f"{r['backend']:9s} {r['query_engine']:8s} {r['actions_per_s']:9.0f} actions/s  "
                f"real-time x{r['real_time_factor']:9.0f}  bumps {100 * r['bump_rate']:4.1f}%  "
                f"({r['actions']} actions)"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
