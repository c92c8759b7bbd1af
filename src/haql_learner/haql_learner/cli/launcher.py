"""``haql-launch``: the robot experiment as a node graph, every node its own process, recorded to MCAP.

    haql-launch --algorithms haql,q --sessions 1 --episodes 6 --max-steps 2000 --bag bags/run.mcap

For each (algorithm, session) it starts ``simulator`` (haql_sim), ``mcl`` (haql_localization) and
``heuristic`` + ``learner`` (haql_learner), each found the way ``ros2 run`` finds it
(``haql_ros.run.resolve_executable``: ``<prefix>/lib/<pkg>/<exe>`` from the ament index), waits for the
learner to finish and stops the others; one ``recorder`` (haql_ros) records every topic of the whole run, one
``scene`` (haql_learner) publishes its markers (``--no-scene``: none), and with ``--live`` one ``live``
(haql_ros) serves every topic to the Foxglove app on ``ws://localhost:8765`` (``--live-port``).
The run gets its own ``ROS_DOMAIN_ID`` (claimed with ``haql_ros.domain.claim_domain_id``) and
localhost-only discovery. Seeds per session are those of the in-process driver (``haql-robot``).

Shutdown: processes are stopped SIGINT -> SIGTERM -> SIGKILL, the recorder last, so the bag is complete.
Ctrl-C does the same. If any node dies while a session runs, the run stops with a one-line message naming
the node, its exit code and its log file; the bag is still closed properly. Exit codes: 0 done, 1 a node
failed, 2 usage error, 130 interrupted.
"""

from __future__ import annotations

import argparse
import functools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from haql_core.cli_errors import cli_main, die_with_parent
from haql_core.params import add_config_arguments

from ..core.learner import LearnerConfig
from ..core.session import robot_session_seeds
from ..core.simulated import particle_bounds
from .progress import RunProgress

__all__ = ["GraphRun", "main", "session_parameters"]

DEFAULT_CONCURRENCY = 4
"""Sessions in flight of ``--concurrency auto`` with more than two sessions. Measured (``haql-robot-bench --arena
paper --sessions 8 --concurrency 1,2,4,8``, Q-learning, 1,500-step cap, README "The whole experiment through the
node graph"): 118, 192, 208, 214 actions/s end to end on this 2-core machine (K = 1 restarts the nodes for every
session); 4 is within 3 % of 8 with half the threads."""

CLOUD_EVERY = 20
"""The mcl node publishes ``particle_cloud`` every this many updates in launched runs (node default 5): at 150-200
actions/s that is still 8-10 clouds per second for Foxglove, and a quarter of the bytes the recorder compresses."""


class LaunchError(RuntimeError):
    """The run cannot continue (a node died, an executable is missing); one-line message."""


def _resolve(spec: str) -> list[str]:
    """Command of an executable: ``pkg/exe`` as ``ros2 run`` finds it, or a ``.py`` file run by this python."""
    if spec.endswith(".py"):
        if not Path(spec).is_file():
            raise LaunchError(f"executable script {spec} not found")
        return [sys.executable, spec]
    from haql_ros.run import ResolveError, resolve_executable

    pkg, _, exe = spec.partition("/")
    try:
        return [str(resolve_executable(pkg, exe))]
    except ResolveError as exc:
        raise LaunchError(str(exc)) from None


def _params(d: dict) -> list[str]:
    out = ["--ros-args"]
    for k, v in d.items():
        if isinstance(v, bool):
            v = "true" if v else "false"
        out += ["-p", f"{k}:={v}"]
    return out


class _Proc:
    def __init__(self, name: str, argv: list[str], env: dict, log_dir: Path):
        self.name = name
        self.log_path = log_dir / f"{name}.log"
        self._log = open(self.log_path, "ab")
        # No orphans: the kernel sends SIGTERM when the launcher dies, however it dies (even SIGKILL), and the
        # node's own parent watch (HAQL_PARENT_PID, haql_ros.node_main) covers processes behind a wrapper.
        parent = os.getpid()
        self.p = subprocess.Popen(
            argv,
            env={**env, "HAQL_PARENT_PID": str(parent)},
            stdout=self._log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            preexec_fn=functools.partial(die_with_parent, signal.SIGTERM, parent),
        )

    def poll(self):
        return self.p.poll()

    def stop(self, timeout: float = 10.0) -> int | None:
        for sig, t in ((signal.SIGINT, timeout), (signal.SIGTERM, 5.0)):
            if self.p.poll() is not None:
                break
            self.p.send_signal(sig)
            try:
                self.p.wait(timeout=t)
            except subprocess.TimeoutExpired:
                continue
        if self.p.poll() is None:
            try:
                os.killpg(self.p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.p.wait(timeout=10)
        self._log.close()
        return self.p.returncode

    def tail(self, n: int = 1) -> str:
        try:
            lines = [s for s in self.log_path.read_text(errors="replace").splitlines() if s.strip()]
        except OSError:
            return ""
        return " | ".join(lines[-n:])


def session_parameters(
    algorithm: str,
    session: int,
    seed: int,
    learner: dict,
    particles: int,
    timeout: float,
    map_yaml: str = "",
    geometry: dict | None = None,
    sim: dict | None = None,
    recorders: int = 1,
    cloud_every: int = CLOUD_EVERY,
) -> dict[str, dict]:
    """ROS parameters of the simulator, mcl, heuristic and learner nodes of one session.

    haql-launch and the ``ros2 launch`` file both use this: seeds derived from ``seed`` and ``session`` as in
    ``haql-robot``.

    ``learner``: LearnerConfig fields; ``geometry``: state grid / goal parameters; ``sim``: extra SimConfig fields;
    ``recorders``: the nodes that subscribe to ``learning_step`` and ``episode_summary`` from the start (the
    recorder, and the scene node when it runs): the learner takes its first step only once all of them did, so
    the bag cannot miss the first steps (another subscriber alone must not let it start). The simulator and mcl
    offer their services only once the recorder matched each of their topics (``/tf`` included), so the bag
    cannot miss the first reset either.
    The nodes that consume time run on the simulator's ``/clock`` (``use_sim_time``); the recorder, as rosbag2 by
    default, logs DDS receive times (wall clock), which the throughput figures are measured from.
    """
    _, sim_seed, mcl_seed = robot_session_seeds(seed, session)
    geometry = geometry or {}
    m = {"map_yaml": map_yaml} if map_yaml else {}
    sim_time = {"use_sim_time": True}  # the simulator's /clock; it is the clock source itself
    return {
        "simulator": {"seed": sim_seed, "wait_for_subscribers": 1, **m, **(sim or {})},
        "mcl": {
            "seed": mcl_seed,
            "wait_for_subscribers": 1,
            **particle_bounds(particles),
            "particle_cloud_every": int(cloud_every),
            **m,
            **sim_time,
        },
        "heuristic": {"eta": float(learner.get("eta", 5.0)), "wait_for_subscribers": 1, **geometry, **sim_time},
        "learner": {
            **learner,
            **geometry,
            "algorithm": algorithm,
            "seed": seed,
            "session": session,
            "timeout": timeout,
            "wait_for_subscribers": int(recorders),
            **sim_time,
        },
    }


def graph_parameters(
    runs: list[tuple[str, int]],
    concurrency: int,
    seed: int,
    learner: dict,
    particles: int,
    timeout: float,
    map_yaml: str = "",
    geometry: dict | None = None,
    sim: dict | None = None,
    recorders: int = 1,
    cloud_every: int = 0,
) -> dict[str, dict]:
    """ROS parameters of the multi-robot graph: one simulator, mcl, heuristic and learner node for every run.

    The simulator, mcl and heuristic nodes host robots (``host_robots``); the learner runs ``runs``
    (``(algorithm, session)`` pairs), ``concurrency`` at a time, each robot under ``ALGORITHM/sNN`` with the seeds
    of :func:`session_parameters` (so session k's episodes are the same as when it runs alone). Nobody runs on
    simulated time: each world has its own clock, every message carries its sensor stamp. A robot's services
    appear only once ``recorders`` subscribers matched its topics, so the bag misses nothing.
    """
    geometry = geometry or {}
    m = {"map_yaml": map_yaml} if map_yaml else {}
    host = {"host_robots": True, "wait_for_subscribers": 1}  # the recorder
    return {
        "simulator": {**host, **m, **(sim or {})},
        "mcl": {**host, **particle_bounds(particles), "particle_cloud_every": int(cloud_every), **m},
        "heuristic": {**host, "eta": float(learner.get("eta", 5.0)), **geometry},
        "learner": {
            **learner,
            **geometry,
            "runs": "[" + ",".join(f'"{a}:{k}"' for a, k in runs) + "]",
            "concurrency": int(concurrency),
            "seed": seed,
            "timeout": timeout,
            "wait_for_subscribers": int(recorders),
        },
    }


def _read_progress(path: Path) -> tuple[int, ...] | None:
    """The learner's progress line ``episode step episodes_done actions [runs_done]``, None before the first one."""
    try:
        values = tuple(int(v) for v in path.read_text().splitlines()[0].split())
    except (OSError, ValueError, IndexError):
        return None
    return values if len(values) in (4, 5) else None


def port_problem(port: int, host: str = "127.0.0.1") -> str:
    """'' when ``host:port`` can be listened on now, else why not (checked before anything starts)."""
    import socket

    if port == 0:
        return ""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, port))
        except OSError as exc:
            return f"{host}:{port} is not free ({exc.strerror}); another live view or Foxglove bridge may hold it"
    return ""


class GraphRun:
    """One launched run: domain, log directory, recorder, and per-session node groups."""

    def __init__(
        self,
        bag: Path,
        log_dir: Path,
        domain_id: int | None = None,
        executables: dict | None = None,
        overwrite: bool = False,
    ):
        """Claim a domain id (unless given) and prepare the environment of the child processes."""
        self.bag = bag
        self.overwrite = overwrite
        self.log_dir = log_dir
        log_dir.mkdir(parents=True, exist_ok=True)
        self.lease = None
        if domain_id is None:
            from haql_ros.domain import claim_domain_id

            self.lease = claim_domain_id()
            domain_id = self.lease.domain_id
        self.domain_id = domain_id
        self.env = dict(
            os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1"
        )
        self.exe = {
            "simulator": "haql_sim/simulator",
            "mcl": "haql_localization/mcl",
            "heuristic": "haql_learner/heuristic",
            "learner": "haql_learner/learner",
            "recorder": "haql_ros/recorder",
            "scene": "haql_learner/scene",
            "live": "haql_ros/live",
            **(executables or {}),
        }
        self.procs: list[_Proc] = []
        self.recorder: _Proc | None = None
        self.scene: _Proc | None = None
        self.live: _Proc | None = None
        self.live_reported = False

    def start(self, name: str, params: dict, tag: str = "") -> _Proc:
        """Start one node process with ROS parameters."""
        kind = name.split("#")[0]
        argv = _resolve(self.exe[kind]) + _params(params)
        p = _Proc(name + tag, argv, self.env, self.log_dir)
        self.procs.append(p)
        return p

    def start_recorder(self) -> None:
        """Start the recorder of the whole run (all topics)."""
        self.bag.parent.mkdir(parents=True, exist_ok=True)
        self.recorder = self.start("recorder", {"output": str(self.bag), "overwrite": self.overwrite})

    def start_scene(self) -> None:
        """Start the scene node of the whole run (markers for visualisers, recorded)."""
        self.scene = self.start("scene", {})

    def start_live(self, port: int, topics: list[str]) -> None:
        """Start the live view (Foxglove WebSocket server) of the whole run."""
        params = {"port": port}
        if topics:
            params["topics"] = "[" + ",".join(topics) + "]"
        self.live = self.start("live", params)

    def live_problem(self) -> str:
        """Once, when the live view has exited: one line with its message (the run goes on without it)."""
        if self.live is None or self.live_reported or self.live.poll() is None:
            return ""
        self.live_reported = True
        return (
            f"the live view exited with code {self.live.poll()}: {self.live.tail()} (the run goes on "
            f"without it; log {self.live.log_path})"
        )

    def run_session(self, algorithm: str, session: int, params: dict[str, dict], progress=None) -> None:
        """Start simulator, mcl, heuristic, learner for one session; wait for the learner; stop the group.

        ``params``: the nodes' parameters (:func:`session_parameters`); ``progress``: called with the learner's
        progress line ``(episode, step, episodes_done, actions)`` while it runs.
        """
        tag = f"_{algorithm}_{session}"
        group = [self.start(name, params[name], tag) for name in ("simulator", "mcl", "heuristic")]
        lp = params["learner"]
        progress_file = self.log_dir / f"progress{tag}.txt"
        if progress is not None:
            progress_file.unlink(missing_ok=True)
            lp = {**lp, "progress_file": str(progress_file)}
        lrn = self.start("learner", lp, tag)
        group.append(lrn)
        self._supervise(group, progress_file, progress, lambda: f" during {algorithm} session {session}")

    def _supervise(self, group: list, progress_file: Path, progress, context) -> None:
        """Wait for the learner (``group[-1]``), feeding ``progress`` from ``progress_file``; stop ``group`` after.

        A node that exits early raises :class:`LaunchError` naming it, with ``context()`` (session, or sessions in
        flight).
        """
        lrn = group[-1]
        try:
            while True:
                rc = lrn.poll()
                if rc is not None:
                    if rc != 0:
                        raise LaunchError(
                            f"node learner exited with code {rc}{context()}: {lrn.tail()} (log {lrn.log_path})"
                        )
                    break
                for p in group[:-1] + [q for q in (self.recorder, self.scene) if q is not None]:
                    rc = p.poll()
                    if rc is not None:
                        raise LaunchError(
                            f"node {p.name} exited with code {rc}{context()}: {p.tail()} (log {p.log_path})"
                        )
                problem = self.live_problem()
                if problem:
                    print(f"haql-launch: warning: {problem}", file=sys.stderr, flush=True)
                if progress is not None:
                    progress(_read_progress(progress_file))
                time.sleep(0.05)
        finally:
            for p in reversed(group):
                p.stop()

    def run_graph(self, params: dict[str, dict], progress=None) -> None:
        """Start the multi-robot graph (:func:`graph_parameters`), wait for the learner, stop the nodes.

        A node that dies stops the run with its name and the sessions in flight (the learner's progress file).
        """
        group = [self.start(name, params[name]) for name in ("simulator", "mcl", "heuristic")]
        progress_file = self.log_dir / "progress.txt"
        progress_file.unlink(missing_ok=True)
        lrn = self.start("learner", {**params["learner"], "progress_file": str(progress_file)})
        group.append(lrn)

        def in_flight() -> str:
            try:
                lines = progress_file.read_text().splitlines()
            except OSError:
                return ""
            return f" (sessions in flight: {lines[1]})" if len(lines) > 1 and lines[1].strip() else ""

        self._supervise(group, progress_file, progress, in_flight)

    def close(self) -> None:
        """Stop every process, the recorder last (the bag gets its summary), release the domain id."""
        for p in reversed(self.procs):
            if p is not self.recorder:
                p.stop()
        if self.recorder is not None:
            self.recorder.stop(timeout=20.0)
        if self.lease is not None:
            self.lease.release()
            self.lease = None

    def recorder_problem(self) -> str:
        """'' if the recorder closed the bag cleanly, else a one-line description with the way to recover it."""
        rec = self.recorder
        if rec is None:
            return ""
        rc = rec.p.returncode
        if rc == 0 and self.bag.exists():
            return ""
        from haql_ros.mcap_writer import partial_path

        part = partial_path(self.bag, rec.p.pid)
        how = (
            f"the recording is in {part}: haql-bag-recover {part}"
            if part.exists()
            else f"no recording was left (see {rec.log_path})"
        )
        return f"the recorder failed (exit code {rc}: {rec.tail()}); {how}"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="haql-launch",
        description="Run the Sec. 6.3 robot experiment as a ROS 2 "
        "node graph (separate processes) and record it to MCAP.",
    )
    p.add_argument("--algorithms", default="haql,q", help="comma-separated, run in this order (haql,q)")
    p.add_argument("--sessions", type=int, default=1, help="sessions per algorithm")
    p.add_argument("--first-session", type=int, default=0, help="index of the first session")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--particles", type=int, default=10000)
    p.add_argument("--bag", default="", help="output bag (default bags/<run-name>.mcap); an existing one is refused")
    p.add_argument("--overwrite", action="store_true", help="replace an existing bag")
    p.add_argument("--run-name", default="", help="run name (default robot_<UTC time>)")
    p.add_argument("--timeout", type=float, default=60.0, help="per-wait timeout of the learner (s)")
    p.add_argument(
        "--map",
        default="",
        help="map_server yaml of the arena (simulator and mcl; haql-grid's --map is an ASCII grid instead)",
    )
    p.add_argument(
        "--translation-stop",
        choices=("contact", "turnable"),
        default="contact",
        help="simulator: AHEAD/BACK stop at contact (default, SimConfig.translation_stop) or while the "
        "robot can still turn (turnable)",
    )
    p.add_argument(
        "--executable",
        action="append",
        default=[],
        metavar="NODE=PKG/EXE",
        help="use another executable for a node (simulator, mcl, heuristic, learner, recorder); "
        "PKG/EXE as ros2 run, or a .py file",
    )
    p.add_argument(
        "--set",
        "--param",
        "--geometry",
        dest="set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a learner node parameter (LearnerConfig field or node parameter, see the learner README) or "
        "a state grid / goal parameter of learner and heuristic (cells_x, cells_y, cell_size, "
        "heading_sectors, goal_x_min, goal_x_max, goal_y_min, goal_y_max), repeatable; --param and "
        "--geometry are older spellings of --set",
    )
    p.add_argument(
        "--live",
        action="store_true",
        help="serve every topic live to the Foxglove app "
        "(Foxglove WebSocket protocol on ws://localhost:PORT; node haql_ros/live)",
    )
    p.add_argument("--live-port", type=int, default=8765, help="port of the live view (8765, Foxglove's default)")
    p.add_argument("--live-topics", default="", help="comma-separated topics for the live view (default: all)")
    p.add_argument(
        "--concurrency",
        default="auto",
        help=f"sessions in flight: above 1 one simulator, mcl, heuristic and learner process hosts every session, "
        "each under its namespace ALGORITHM/sNN (haql_ros.robots), no scene node; 1 = one session at a time in the "
        f"root namespace, fresh nodes per session; auto (default) = 1 for at most two sessions, else "
        f"{DEFAULT_CONCURRENCY} (measured: README, 'The whole experiment through the node graph')",
    )
    p.add_argument(
        "--particle-cloud-every",
        type=int,
        default=-1,
        help="mcl publishes particle_cloud every N updates (0 = never; default: 20 when at most two sessions run, "
        f"else 0: a 10,000-particle cloud is 560 kB, and the paper-scale run makes {2_490_000:,} updates)",
    )
    p.add_argument("--no-scene", action="store_true", help="do not start the scene node (markers)")
    p.add_argument(
        "--no-progress", action="store_true", help="no progress bar (it is off anyway when stderr is not a terminal)"
    )
    g = p.add_argument_group("learner (LearnerConfig: Bianchi et al. (2008), Sec. 6.3)")
    add_config_arguments(g, LearnerConfig, exclude=("algorithm",))
    return p


class _Usage(Exception):
    """A bad flag; one line, exit code 2."""


def _check_flags(a) -> tuple[list[str], dict, dict, dict]:
    """Validate every flag before anything starts; return (algorithms, learner, geometry, executables).

    Learner values (``--episodes``, ``--eta``, ``--set``, ...) go through the learner node's own parameter
    table (:func:`haql_learner.nodes.learner_node.learner_node_parameters`), geometry through the state grid's.
    """
    from haql_core.params import build_config, check_values, config_values, parse_assignment

    from ..nodes.learner_node import learner_node_parameters
    from ..core.state import geometry_from_values, geometry_parameters

    algs = [s.strip() for s in a.algorithms.split(",") if s.strip()]
    if not algs or set(algs) - {"q", "haql"}:
        raise _Usage(f"--algorithms must be a subset of q,haql, got {a.algorithms!r}")
    if a.sessions < 1 or a.first_session < 0 or a.particles < 1 or a.seed < 0:
        raise _Usage("--sessions and --particles must be >= 1, --first-session and --seed >= 0")
    if a.concurrency != "auto" and not (a.concurrency.isdigit() and int(a.concurrency) >= 1):
        raise _Usage(f"--concurrency must be auto or an integer >= 1, got {a.concurrency!r}")
    if a.particle_cloud_every < -1:
        raise _Usage(f"--particle-cloud-every must be >= 0, got {a.particle_cloud_every}")
    try:
        learner = {**config_values(a, LearnerConfig, exclude=("algorithm",)), "timeout": a.timeout}
        gtable = geometry_parameters()
        geometry = {}
        for kv in a.set:
            k, v = parse_assignment(kv, "--set")
            (geometry if k in gtable else learner)[k] = v
        table = learner_node_parameters()
        learner = {k: v for k, v in check_values(table, learner).items() if k in learner}
        build_config(LearnerConfig, table, learner)
        geometry = {k: v for k, v in check_values(gtable, geometry).items() if k in geometry}
        geometry_from_values(check_values(gtable, geometry))
    except ValueError as exc:
        raise _Usage(str(exc)) from None
    learner.pop("timeout")
    if a.map:
        from haql_core.occupancy_map import MapFormatError, load_map

        try:
            load_map(a.map)
        except MapFormatError as exc:
            raise _Usage(f"--map: {exc}") from None
    exes = {}
    for kv in a.executable:
        k, sep, v = kv.partition("=")
        if not sep or k not in ("simulator", "mcl", "heuristic", "learner", "recorder", "scene", "live"):
            raise _Usage(
                f"--executable {kv!r}: expected NODE=PKG/EXE with NODE one of simulator, mcl, heuristic, "
                "learner, recorder, scene, live"
            )
        exes[k] = v
    if a.live:
        if not 0 <= a.live_port <= 65535:
            raise _Usage(f"--live-port must be 0..65535, got {a.live_port}")
        problem = port_problem(a.live_port)
        if problem:
            raise _Usage(f"--live-port: {problem}; choose another --live-port")
    return algs, learner, geometry, exes


@cli_main("haql-launch")
def main(argv=None) -> int:
    """Console entry point ``haql-launch``."""
    a = _parser().parse_args(argv)
    try:
        algs, learner, geometry, exes = _check_flags(a)
    except _Usage as exc:
        print(f"haql-launch: error: {exc}", file=sys.stderr)
        return 2
    name = a.run_name or time.strftime("robot_%Y%m%d_%H%M%S", time.gmtime())
    bag = Path(a.bag) if a.bag else Path("bags") / f"{name}.mcap"
    if bag.exists() and not a.overwrite:
        print(
            f"haql-launch: error: {bag} exists; refusing to overwrite a recording (choose another --bag or "
            "--run-name, or pass --overwrite)",
            file=sys.stderr,
        )
        return 2
    try:
        run = GraphRun(bag, bag.parent / f"{bag.stem}_logs", executables=exes, overwrite=a.overwrite)
    except RuntimeError as exc:
        print(f"haql-launch: error: {exc}", file=sys.stderr)
        return 1
    interrupted = False

    def _sigterm(*_):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, _sigterm)
    code = 0
    t0 = time.perf_counter()
    try:
        print(f"haql-launch: run {name}, ROS_DOMAIN_ID={run.domain_id}, bag {bag}, logs {run.log_dir}", flush=True)
        runs = [(alg, k) for alg in algs for k in range(a.first_session, a.first_session + a.sessions)]
        wanted = (1 if len(runs) <= 2 else DEFAULT_CONCURRENCY) if a.concurrency == "auto" else int(a.concurrency)
        concurrency = min(wanted, len(runs))
        run.start_recorder()
        observers = 1  # the learner waits for the recorder (and the scene node) before its first step
        if not a.no_scene and concurrency == 1:  # the scene node draws the root-namespace robot
            run.start_scene()
            observers += 1
        if a.live:
            topics = [t.strip() for t in a.live_topics.split(",") if t.strip()]
            run.start_live(a.live_port, topics)
            where = f"ws://localhost:{a.live_port}" if a.live_port else f"a free port (see {run.live.log_path})"
            print(
                f"haql-launch: live view on {where} (Foxglove: Open connection, Foxglove WebSocket; layout "
                "docs/foxglove/haql_layout.json)",
                flush=True,
            )
        cloud_every = a.particle_cloud_every if a.particle_cloud_every >= 0 else (CLOUD_EVERY if len(runs) <= 2 else 0)
        sim = {"translation_stop": a.translation_stop}
        bar = RunProgress(len(runs), int(learner.get("episodes", LearnerConfig.episodes)), enabled=not a.no_progress)
        if concurrency > 1:
            print(
                f"haql-launch: {len(runs)} sessions, {concurrency} in flight, one process per node kind "
                "(namespaces ALGORITHM/sNN)",
                flush=True,
            )
            params = graph_parameters(
                runs,
                concurrency,
                a.seed,
                learner,
                a.particles,
                a.timeout,
                a.map,
                geometry,
                sim,
                observers,
                cloud_every,
            )
            run.run_graph(params, progress=lambda pr: bar.update_many(pr, concurrency))
        else:
            for alg, k in runs:
                t = time.perf_counter()
                bar.start_session(f"{alg} {k}")
                params = session_parameters(
                    alg, k, a.seed, learner, a.particles, a.timeout, a.map, geometry, sim, observers, cloud_every
                )
                run.run_session(alg, k, params, progress=bar.update)
                bar.end_session()
                bar.write(f"haql-launch: {alg} session {k} done in {time.perf_counter() - t:.1f} s")
        bar.close()
    except LaunchError as exc:
        print(f"haql-launch: error: {exc}", file=sys.stderr, flush=True)
        code = 1
    except KeyboardInterrupt:
        interrupted = True
        code = 130
    finally:
        if "bar" in locals():
            bar.close()
        run.close()
        signal.signal(signal.SIGTERM, old)
    problem = run.recorder_problem()
    if problem:
        print(f"haql-launch: error: {problem}", file=sys.stderr, flush=True)
        return code or 1
    if interrupted:
        print(f"haql-launch: interrupted; bag closed: {bag}", file=sys.stderr, flush=True)
    else:
        print(f"haql-launch: bag {bag} ({time.perf_counter() - t0:.1f} s)", flush=True)
    return code


if __name__ == "__main__":
    sys.exit(main())
