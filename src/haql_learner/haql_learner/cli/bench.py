"""``haql-robot-bench``: closed-loop actions/s of the node graph next to the in-process driver, same seed.

Runs one session with the same seed, map and parameters in both drivers:

1. in-process (:class:`~haql_learner.core.simulated.SimulatedRobot`: the simulator and MCL cores, no ROS), timed from
   the first reset to the end of the session, ``--repeat`` times (median rate; a 1-2 s run varies by up to 2x
   on a shared machine; every run must take the same steps);
2. through the node graph (``haql-launch``: simulator, mcl, heuristic, learner, recorder as separate
   processes), timed from the recorder's receive times of the first and the last ``learning_step`` in the bag
   (start-up excluded).

``--sessions N [--concurrency K,K...]`` (multi-session mode): N sessions in-process one after the other and
through the graph at each concurrency K (K sessions in flight: the multi-robot graph of ``haql-launch
--concurrency``), with the rates, their ratio, the CPU per action by node and whether every session took the
same steps in every episode.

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
    algorithm: str,
    episodes: int,
    max_steps: int,
    seed: int,
    particles: int,
    map_yaml: str,
    geometry: dict,
    session: int = 0,
) -> dict:
    """One in-process session (``session``'s seeds); returns steps per episode, actions and wall seconds."""
    from ..core.session import robot_session_seeds
    from ..core.learner import LearnerConfig
    from ..core.session import run_session
    from ..core.simulated import SimulatedRobot, SimulatedRobotConfig
    from ..core.state import geometry_from_values

    lss, sim_seed, mcl_seed = robot_session_seeds(seed, session)
    env = SimulatedRobot(
        SimulatedRobotConfig(sim_seed=sim_seed, mcl_seed=mcl_seed, particles=particles, map_yaml=map_yaml)
    )
    space, goal = geometry_from_values(geometry)
    cfg = LearnerConfig(algorithm=algorithm, episodes=episodes, max_steps=max_steps)
    try:
        t0 = time.perf_counter()
        res = run_session(env, cfg, np.random.default_rng(lss), session=session, space=space, goal=goal)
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
    """Steps per episode and actions/s between the first and last learning_step of a graph-run bag.

    ``steps``: steps per episode of the first session in the bag; ``sessions``: ``{"alg/k": steps per episode}``
    of every session (a multi-robot bag has one ``learning_step`` topic per session namespace).
    """
    from ..core.bag import _STEP, iter_messages

    times, per_episode = [], {}
    for schema, _, message, msg in iter_messages(bag):
        if schema is None or schema.name != _STEP:
            continue
        times.append(message.log_time)
        key = f"{msg.algorithm}/{int(msg.session)}"
        eps = per_episode.setdefault(key, {})
        eps[int(msg.episode)] = eps.get(int(msg.episode), 0) + 1
    if len(times) < 2:
        raise ValueError(f"{bag}: fewer than 2 learning_step messages")
    span = (max(times) - min(times)) / 1e9
    n = len(times)
    sessions = {k: [v[e] for e in sorted(v)] for k, v in sorted(per_episode.items())}
    return {
        "steps": next(iter(sessions.values())),
        "sessions": sessions,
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


def _geometry_and_map(arena: str) -> tuple[dict, str, list[str]]:
    """State grid/goal, map yaml and the haql-launch flags of ``--arena``."""
    from .main_job import DEMO_GEOMETRY, DEMO_MAP
    from ..core.state import GEOMETRY_PARAMETERS

    geometry = {k: p.default for k, p in GEOMETRY_PARAMETERS.items()}
    if arena != "demo":
        return geometry, "", []
    geometry.update(DEMO_GEOMETRY)
    extra = ["--map", str(DEMO_MAP)] + [x for k, v in DEMO_GEOMETRY.items() for x in ("--set", f"{k}={v}")]
    return geometry, str(DEMO_MAP), extra


def _graph_run(a, extra: list[str], sessions: int) -> tuple[int, dict | None]:
    """One haql-launch run of ``sessions`` sessions (``extra``: more haql-launch flags); (exit code, graph figures)."""
    from .launcher import main as launch

    with tempfile.TemporaryDirectory(prefix="haql_bench_") as tmp:
        bag = Path(tmp) / "bench.mcap"
        with ChildCpuSampler() as cpu:
            code = launch(
                [
                    *("--algorithms", a.algorithm, "--sessions", str(sessions), "--episodes", str(a.episodes)),
                    *("--max-steps", str(a.max_steps), "--seed", str(a.seed), "--particles", str(a.particles)),
                    *("--bag", str(bag), "--run-name", "bench"),
                    *extra,
                ]
            )
        if code != 0:
            return code, None
        graph = graph_rate(bag)
    nodes = ("simulator", "mcl", "heuristic", "learner", "recorder")
    per_node = {k: v for k, v in cpu.per_name().items() if k in nodes}
    graph["cpu_ms_per_action"] = {k: 1e3 * v / graph["actions"] for k, v in sorted(per_node.items())}
    return 0, graph


def _multi_session(a) -> int:
    """Multi-session mode: graph actions/s at each concurrency next to the in-process driver, same sessions."""
    from .launcher import DEFAULT_CONCURRENCY

    if min(a.sessions, a.episodes, a.max_steps, a.particles) < 1:
        print(
            "haql-robot-bench: error: --sessions, --episodes, --max-steps and --particles must be >= 1", file=sys.stderr
        )
        return 2
    try:
        ks = [int(k) for k in a.concurrency.split(",") if k.strip()] or sorted({1, DEFAULT_CONCURRENCY})
    except ValueError:
        print(f"haql-robot-bench: error: --concurrency: expected K[,K...], got {a.concurrency!r}", file=sys.stderr)
        return 2
    if min(ks) < 1:
        print("haql-robot-bench: error: --concurrency values must be >= 1", file=sys.stderr)
        return 2
    geometry, map_yaml, extra = _geometry_and_map(a.arena)
    print(
        f"{a.sessions} sessions of {a.algorithm}, {a.episodes} episodes, cap {a.max_steps}, seed {a.seed}, "
        f"{a.particles} particles, {a.arena} arena",
        flush=True,
    )
    mine = [
        in_process_rate(a.algorithm, a.episodes, a.max_steps, a.seed, a.particles, map_yaml, geometry, k)
        for k in range(a.sessions)
    ]
    actions, seconds = sum(r["actions"] for r in mine), sum(r["seconds"] for r in mine)
    ref = {f"{a.algorithm}/{k}": r["steps"] for k, r in enumerate(mine)}
    print(
        f"in-process (one worker): {actions} actions in {seconds:.1f} s = {actions / seconds:.0f} actions/s", flush=True
    )
    rows, same_all = [], True
    for k in ks:
        code, graph = _graph_run(a, ["--concurrency", str(k), "--no-scene", "--no-progress", *extra], a.sessions)
        if graph is None:
            print(
                f"haql-robot-bench: error: the graph run with --concurrency {k} failed (exit {code})", file=sys.stderr
            )
            return code
        same = graph["sessions"] == ref
        same_all &= same
        cells = ", ".join(f"{n} {v:.2f}" for n, v in graph["cpu_ms_per_action"].items())
        ratio = graph["actions_per_s"] / (actions / seconds)
        print(
            f"graph, concurrency {k}: {graph['actions']} actions in {graph['seconds']:.1f} s = "
            f"{graph['actions_per_s']:.0f} actions/s, ratio to in-process {ratio:.3f}; CPU per action (ms, start-up "
            f"included) {cells}, total {sum(graph['cpu_ms_per_action'].values()):.2f}; same steps per episode as "
            f"in-process: {'yes' if same else 'NO'}",
            flush=True,
        )
        rows.append({"concurrency": k, "graph": graph, "ratio": ratio, "same_steps": same})
    if a.out is not None:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(
            json.dumps(
                {
                    "args": {k: str(v) for k, v in vars(a).items()},
                    "in_process": {"actions": actions, "seconds": seconds, "steps": ref},
                    "graph": rows,
                },
                indent=2,
            )
        )
    return 0 if same_all else 1


@cli_main("haql-robot-bench")
def main(argv=None) -> int:
    """Console entry point ``haql-robot-bench``."""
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
    p.add_argument(
        "--sessions",
        type=int,
        default=1,
        help="multi-session mode (> 1): this many sessions, through the graph at every --concurrency and "
        "in-process one after the other (one worker); rates over all of them",
    )
    p.add_argument(
        "--concurrency",
        default="",
        help="comma-separated sessions in flight for the graph runs (multi-session mode; default 1 and "
        "haql-launch's default for many sessions)",
    )
    p.add_argument("--out", type=Path, default=None, help="write the figures as JSON here")
    a = p.parse_args(argv)
    if a.sessions > 1 or a.concurrency:
        return _multi_session(a)
    if min(a.episodes, a.max_steps, a.particles, a.repeat) < 1:
        print(
            "haql-robot-bench: error: --episodes, --max-steps, --particles and --repeat must be >= 1", file=sys.stderr
        )
        return 2
    geometry, map_yaml, extra = _geometry_and_map(a.arena)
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
    code, graph = _graph_run(a, extra, 1)
    if graph is None:
        print(f"haql-robot-bench: error: the graph run failed (exit {code})", file=sys.stderr)
        return code
    same = graph["steps"] == mine["steps"]
    ratio = graph["actions_per_s"] / mine["actions_per_s"]
    print(
        f"graph:      {graph['actions']} actions in {graph['seconds']:.1f} s = "
        f"{graph['actions_per_s']:.0f} actions/s (first to last learning_step, start-up excluded)"
    )
    if graph["cpu_ms_per_action"]:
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
