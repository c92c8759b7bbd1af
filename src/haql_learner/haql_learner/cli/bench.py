"""``haql-robot-bench``: closed-loop actions/s of the node graph next to the in-process driver, same seed.

Runs one session with the same seed, map and parameters in both drivers:

1. in-process (:class:`~haql_learner.core.simulated.SimulatedRobot`: the simulator and MCL cores, no ROS), timed from
   the first reset to the end of the session, ``--repeat`` times (median rate; a 1-2 s run varies by up to 2x
   on a shared machine; every run must take the same steps);
2. through the node graph (``haql-launch``: simulator, mcl, heuristic, learner, recorder as separate
   processes), timed from the recorder's receive times of the first and the last ``learning_step`` in the bag
   (start-up excluded).

Prints both rates, their ratio (issue 7's goal: >= 0.7; its floor: >= 200 actions/s through the graph), the
graph's CPU time per action by node (from the children's ``/proc/<pid>/stat``) and whether the two runs took the
same number of steps in every episode (they must: the drivers are equivalent).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
from haql_core.cli_errors import cli_main

__all__ = ["ChildCpuSampler", "graph_rate", "in_process_median", "in_process_rate", "main"]


def in_process_rate(
    algorithm: str, episodes: int, max_steps: int, seed: int, particles: int, map_yaml: str, geometry: dict
) -> dict:
    """One in-process session; returns steps per episode, actions and wall seconds."""
    from ..core.session import robot_session_seeds
    from ..core.learner import LearnerConfig
    from ..core.session import run_session
    from ..core.simulated import SimulatedRobot, SimulatedRobotConfig
    from ..core.state import geometry_from_values

    lss, sim_seed, mcl_seed = robot_session_seeds(seed, 0)
    env = SimulatedRobot(
        SimulatedRobotConfig(sim_seed=sim_seed, mcl_seed=mcl_seed, particles=particles, map_yaml=map_yaml)
    )
    space, goal = geometry_from_values(geometry)
    cfg = LearnerConfig(algorithm=algorithm, episodes=episodes, max_steps=max_steps)
    try:
        t0 = time.perf_counter()
        res = run_session(env, cfg, np.random.default_rng(lss), space=space, goal=goal)
        wall = time.perf_counter() - t0
    finally:
        env.close()
    n = int(res.steps.sum())
    return {"steps": res.steps.tolist(), "actions": n, "seconds": wall, "actions_per_s": n / wall}


def in_process_median(repeat: int, *args) -> dict:
    """:func:`in_process_rate` ``repeat`` times; its result with the median rate (and every run's rate).

    Raises:
        RuntimeError: two runs of the same seed took different steps (the driver would not be deterministic).
    """
    runs = [in_process_rate(*args) for _ in range(repeat)]
    if any(r["steps"] != runs[0]["steps"] for r in runs):
        raise RuntimeError(f"the in-process runs of one seed differ: {[r['steps'] for r in runs]}")
    rates = sorted(r["actions_per_s"] for r in runs)
    return {**runs[0], "actions_per_s": float(np.median(rates)), "runs_actions_per_s": rates}


def graph_rate(bag: Path) -> dict:
    """Steps per episode and actions/s between the first and last learning_step of a one-session graph-run bag."""
    from ..core.bag import iter_messages

    times, per_episode = [], {}
    for _, _, message, msg in iter_messages(bag, topics=["/learning_step"]):
        times.append(message.log_time)
        per_episode[int(msg.episode)] = per_episode.get(int(msg.episode), 0) + 1
    if len(times) < 2:
        raise ValueError(f"{bag}: fewer than 2 learning_step messages")
    span = (max(times) - min(times)) / 1e9
    n = len(times)
    return {
        "steps": [per_episode[e] for e in sorted(per_episode)],
        "actions": n,
        "seconds": span,
        "actions_per_s": (n - 1) / span,
    }


def _script_name(pid: str) -> str:
    """File name of the script a ``python <script>`` process runs (of the executable otherwise)."""
    argv = [a for a in Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0") if a]
    return Path(argv[1 if len(argv) > 1 else 0].decode()).name


class ChildCpuSampler:
    """CPU seconds (user + system) of this process's children, by executable name (Linux ``/proc``).

    A thread reads ``/proc/<pid>/stat`` of every child every ``period`` s; a child's last reading counts (a node
    that exits loses at most its last ``period``). Start-up (imports, numba, discovery) is included.
    """

    def __init__(self, period: float = 0.25):
        self.period, self.cpu = period, {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()

    def _run(self) -> None:
        me, tick = os.getpid(), os.sysconf("SC_CLK_TCK")
        while True:
            for pid in filter(str.isdigit, os.listdir("/proc")):
                try:
                    stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
                    if int(stat[1]) != me:
                        continue
                    # Read the name every time: a child caught between fork and exec (subprocess runs a
                    # preexec_fn there) still shows this process's command line.
                    name = _script_name(pid)
                except (OSError, IndexError, ValueError):
                    continue  # gone meanwhile, or a zombie (empty command line): its last reading counts
                self.cpu[pid] = (name, (int(stat[11]) + int(stat[12])) / tick)
            if self._stop.wait(self.period):
                return

    def per_name(self) -> dict:
        """{executable name: CPU seconds}."""
        out: dict = {}
        for name, seconds in self.cpu.values():
            out[name] = out.get(name, 0.0) + seconds
        return out


@cli_main("haql-robot-bench")
def main(argv=None) -> int:
    """Console entry point ``haql-robot-bench``."""
    from .main_job import DEMO_GEOMETRY, DEMO_MAP

    p = argparse.ArgumentParser(prog="haql-robot-bench", description=__doc__.splitlines()[0])
    p.add_argument("--algorithm", choices=("q", "haql"), default="q")
    p.add_argument("--episodes", type=int, default=3)
    p.add_argument("--max-steps", type=int, default=1500, help="step cap per episode")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--particles", type=int, default=10000)
    p.add_argument(
        "--arena",
        choices=("demo", "paper"),
        default="demo",
        help="demo: the 5 m demo room (default); paper: haql_sim's 10 m arena",
    )
    p.add_argument(
        "--repeat", type=int, default=3, help="in-process runs (the median rate counts; they must take the same steps)"
    )
    p.add_argument("--out", type=Path, default=None, help="write the figures as JSON here")
    a = p.parse_args(argv)
    if min(a.episodes, a.max_steps, a.particles, a.repeat) < 1:
        print(
            "haql-robot-bench: error: --episodes, --max-steps, --particles and --repeat must be >= 1", file=sys.stderr
        )
        return 2
    from .launcher import main as launch
    from ..core.state import GEOMETRY_PARAMETERS

    geometry = {k: p.default for k, p in GEOMETRY_PARAMETERS.items()}
    map_yaml, extra = "", []
    if a.arena == "demo":
        map_yaml = str(DEMO_MAP)
        geometry.update(DEMO_GEOMETRY)
        extra = ["--map", map_yaml] + [x for k, v in DEMO_GEOMETRY.items() for x in ("--set", f"{k}={v}")]
    print(
        f"in-process: {a.algorithm}, {a.episodes} episodes, cap {a.max_steps}, seed {a.seed}, "
        f"{a.particles} particles, {a.arena} arena",
        flush=True,
    )
    try:
        mine = in_process_median(
            a.repeat, a.algorithm, a.episodes, a.max_steps, a.seed, a.particles, map_yaml, geometry
        )
    except RuntimeError as exc:
        print(f"haql-robot-bench: error: {exc}", file=sys.stderr)
        return 1
    print(
        f"in-process: {mine['actions']} actions per run, median of {a.repeat} runs = {mine['actions_per_s']:.0f} "
        f"actions/s (runs: {', '.join(f'{r:.0f}' for r in mine['runs_actions_per_s'])})",
        flush=True,
    )
    with tempfile.TemporaryDirectory(prefix="haql_bench_") as tmp:
        bag = Path(tmp) / "bench.mcap"
        with ChildCpuSampler() as cpu:
            code = launch(
                [
                    "--algorithms",
                    a.algorithm,
                    "--sessions",
                    "1",
                    "--episodes",
                    str(a.episodes),
                    "--max-steps",
                    str(a.max_steps),
                    "--seed",
                    str(a.seed),
                    "--particles",
                    str(a.particles),
                    "--bag",
                    str(bag),
                    "--run-name",
                    "bench",
                    *extra,
                ]
            )
        if code != 0:
            print(f"haql-robot-bench: error: the graph run failed (exit {code})", file=sys.stderr)
            return code
        graph = graph_rate(bag)
    same = graph["steps"] == mine["steps"]
    ratio = graph["actions_per_s"] / mine["actions_per_s"]
    print(
        f"graph:      {graph['actions']} actions in {graph['seconds']:.1f} s = "
        f"{graph['actions_per_s']:.0f} actions/s (first to last learning_step, start-up excluded)"
    )
    nodes = ("simulator", "mcl", "heuristic", "learner", "recorder")
    per_node = {k: v for k, v in cpu.per_name().items() if k in nodes}
    graph["cpu_ms_per_action"] = {k: 1e3 * v / graph["actions"] for k, v in sorted(per_node.items())}
    if per_node:
        cells = ", ".join(f"{k} {v:.2f}" for k, v in graph["cpu_ms_per_action"].items())
        print(
            f"graph CPU per action (ms, start-up included): {cells}; total "
            f"{sum(graph['cpu_ms_per_action'].values()):.2f} (in-process: {1e3 / mine['actions_per_s']:.2f} wall)"
        )
    print(
        f"ratio graph / in-process: {ratio:.3f} (goal >= 0.7); graph >= 200 actions/s: "
        f"{'yes' if graph['actions_per_s'] >= 200 else 'no'}"
    )
    print(f"same steps per episode: {'yes' if same else 'NO'} (in-process {mine['steps']}, graph {graph['steps']})")
    if a.out is not None:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(
            json.dumps(
                {
                    "args": {k: str(v) for k, v in vars(a).items()},
                    "in_process": mine,
                    "graph": graph,
                    "ratio": ratio,
                    "same_steps": same,
                },
                indent=2,
            )
        )
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
