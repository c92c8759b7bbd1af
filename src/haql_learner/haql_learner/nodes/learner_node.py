"""ROS 2 node ``learner`` (``ros2 run haql_learner learner``): the episodes of Q-learning / HAQL over the graph.

A thin wrapper: :func:`haql_learner.core.session.run_session` (the same loop as the in-process driver) runs
against :class:`GraphEnvironment`, which implements reset/step with the simulator's services and waits for
the ``mcl_pose`` whose stamp equals the stamp the simulator answered (never an older one); the ground truth
(recorded, never used for learning) comes with the simulator's answer. For HAQL it sends its own Structure
from Exploration records in one ``build_heuristic`` request at the end of episode ``acceleration_episode - 1``.
Every wait spins the node's executor with ``spin_once`` and ends the run with a one-line error after
``timeout`` seconds. It publishes ``learning_step`` and ``episode_summary``, and the greedy policy
``greedy_policy`` (haql_msgs/GreedyPolicy) every ``greedy_policy_every`` steps and after every episode;
with ``progress_file`` it keeps a one-line progress record there for the launcher's progress bar.

Multi-robot mode (``runs``, e.g. ``[haql:0, haql:1, q:0]``): the node runs every listed session, ``concurrency``
at a time, each in its own thread and under its own namespace ``ALGORITHM/sNN`` (:func:`run_name`): for each it
asks the nodes of ``robot_hosts`` (started with ``host_robots:=true``) to ``~/add_robot`` it with the session's
seeds (those of ``haql-robot``'s session), runs it against ``haql/s07/execute_action``, ``haql/s07/mcl_pose``, ...
and publishes on ``haql/s07/learning_step``, ...; then ``~/remove_robot``. The main thread spins the node; the
session threads wait on :class:`haql_ros.graph.ThreadWaiter`. With many sessions in flight every executor
wake-up finds several ready messages, so its cost is shared (issue 14). A failing session stops the run
with its name.

Reference page: ``src/haql_learner/README.md`` (parameters, topics, services).
"""

from __future__ import annotations

import dataclasses
import functools
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np
import rclpy
from geometry_msgs.msg import PoseWithCovarianceStamped
from haql_ros.graph import GraphTimeout, ThreadWaiter, WaitCancelled, wait_for_publishers, wait_for_subscribers
from haql_core.params import Param, build_config
from haql_ros.node_main import FatalError, UsageError, main_wrapper
from haql_ros.params import ConfigNode, declare_config
from haql_ros.qos import LOSSLESS, RELIABLE
from haql_ros.robots import MainThreadCalls, RobotPort
from haql_ros.service import ServiceCaller, ServiceTimeout
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_srvs.srv import Empty, Trigger

from haql_msgs.msg import EpisodeSummary, GreedyPolicy, LearningStep
from haql_msgs.srv import AddRobot, BuildHeuristic, ExecuteAction, RemoveRobot, ResetRobot

from . import conversions as conv
from ..core.environment import Observation
from ..core.learner import LearnerConfig, learner_parameters
from ..core.scene import greedy_actions, greedy_directions
from ..core.session import robot_session_seeds, run_session
from ..core.state import geometry_from_values, geometry_parameters

__all__ = ["GraphEnvironment", "LearnerNode", "LearnerRun", "main", "parse_runs", "run_name"]

_EXTRA = {
    "seed": Param(
        0,
        "root seed; the session's learner generator is SeedSequence(seed, spawn_key=(session,)).spawn(3)[0]",
        0,
        2**63 - 1,
    ),
    "session": Param(0, "session index (selects the session's seeds, as haql-robot)", 0, 10**9),
    "checkpoint": Param("", "Q-table checkpoint (.npz) written after every episode; empty = none"),
    "resume": Param(False, "continue the session from `checkpoint` if it exists"),
    "pose_topic": Param("mcl_pose", "localization estimate topic (geometry_msgs/PoseWithCovarianceStamped)"),
    "relocalize_service": Param(
        "reinitialize_global_localization",
        "std_srvs/Empty service re-initialising the localization globally before every reset; empty = none",
    ),
    "use_heuristic_node": Param(True, "HAQL: ask the heuristic node (build_heuristic) instead of building in-process"),
    "wait_for_subscribers": Param(
        0,
        "before the first step, wait until learning_step and episode_summary each have this many subscribers (the "
        "launcher sets the nodes that record or draw them from the start: recorder, scene)",
        0,
        1000,
    ),
    "greedy_policy_every": Param(
        100, "publish greedy_policy every this many steps (and after every episode; 0 = after episodes only)", 0, 10**9
    ),
    "progress_file": Param(
        "",
        "keep 'episode step episodes_done actions' of the run in this file (rewritten at "
        "most 4 times a second; the launcher's progress bar reads it); empty = none",
    ),
    "runs": Param(
        [""],
        "multi-robot mode: sessions to run as ALGORITHM:SESSION (haql:0, q:3, ...), each under the namespace "
        "ALGORITHM/sNN on nodes started with host_robots:=true (robot_hosts); empty = one session (algorithm, "
        "session) in the node's namespace",
    ),
    "concurrency": Param(4, "multi-robot mode: sessions in flight at a time (one thread each)", 1, 1000),
    "robot_hosts": Param(
        ["mcl", "heuristic", "simulator"],
        "multi-robot mode: nodes whose ~/add_robot and ~/remove_robot host each run, in this order",
    ),
    "timeout": Param(
        30.0, "seconds to wait for a service answer or a matching message before failing", 0.0, 86400.0, lo_open=True
    ),
}


SWITCH_INTERVAL = 1e-4
"""Python thread switch interval (s) of a multi-robot learner (default 5e-3; see :meth:`LearnerNode._run_many`)."""


def learner_node_parameters() -> dict:
    """Every parameter of the learner node: LearnerConfig fields, :data:`_EXTRA`, the state grid and goal."""
    return {**learner_parameters(), **_EXTRA, **geometry_parameters()}


class GraphEnvironment:
    """RobotEnvironment over the ROS graph (simulator services + localization topic)."""

    def __init__(self, node: Node, executor, pose_topic: str, relocalize: str, timeout: float, port=None, rare=None):
        """Create clients and subscriptions on ``node`` (spun by ``executor``).

        ``executor`` may be a :class:`haql_ros.graph.ThreadWaiter` when another thread spins the node; ``port``
        (a :class:`haql_ros.robots.RobotPort`) puts every name under a robot's namespace and owns the entities;
        ``rare`` = (port, executor) takes the clients called once per episode (reset, relocalization, republish)
        off ``node``, whose wait set then holds only the per-action entities (rclpy rebuilds it every wake-up).
        """
        self.node, self.executor, self.timeout = node, executor, timeout
        self._notify = getattr(executor, "notify", None)
        self._poses: dict[int, tuple] = {}
        port = port or RobotPort(node, "")
        self.port = port
        self.sub_pose = port.subscription(PoseWithCovarianceStamped, pose_topic, self._on_pose, LOSSLESS)
        self._first_reset = True
        self.execute = port.caller(ExecuteAction, "execute_action", executor, timeout)
        rport, rexec = rare or (port, executor)
        self.reset_srv = rport.caller(ResetRobot, "reset", rexec, timeout)
        self.republish = rport.caller(Trigger, "republish", rexec, timeout)
        self.relocalize = rport.caller(Empty, relocalize, rexec, timeout) if relocalize else None
        self.pose_topic = port.topic(pose_topic)
        self.last_stamp_ns = 0

    def _on_pose(self, msg):
        self._poses[conv.stamp_to_ns(msg.header.stamp)] = conv.pose_from_msg(msg)
        if self._notify is not None:
            self._notify()

    def wait_ready(self) -> None:
        """Wait for the simulator services (and the relocalization service)."""
        try:
            self.execute.wait_ready()
            self.reset_srv.wait_ready()
            self.republish.wait_ready()
            if self.relocalize is not None:
                self.relocalize.wait_ready()
            wait_for_publishers(self.sub_pose, self.executor, 1, self.timeout)
        except (ServiceTimeout, GraphTimeout) as exc:
            raise FatalError(f"{exc} (are the simulator and mcl nodes running?)") from None

    def _wait_stamp(self, stamp_ns: int, truth, bumped: bool, timeout: float | None = None) -> Observation | None:
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        while stamp_ns not in self._poses:
            if time.monotonic() > deadline:
                if timeout is not None:
                    return None
                raise FatalError(
                    f"no {self.pose_topic} message with stamp {stamp_ns / 1e9:.3f} s within {self.timeout:g} s"
                )
            self.executor.spin_once(timeout_sec=0.05)
        est = self._poses.pop(stamp_ns)
        for k in [k for k in list(self._poses) if k < stamp_ns]:  # anything older is stale for good
            del self._poses[k]
        self.last_stamp_ns = stamp_ns
        return Observation(
            estimate=est, truth=(float(truth.x), float(truth.y), float(truth.theta)), bumped=bumped, stamp_ns=stamp_ns
        )

    def _call(self, caller, req):
        try:
            res = caller(req)
        except ServiceTimeout as exc:
            raise FatalError(str(exc)) from None
        if hasattr(res, "success") and not res.success:
            raise FatalError(f"service {caller.client.srv_name} failed: {res.message}")
        return res

    def reset(self) -> Observation:
        """Relocalize globally, reset the simulator to a random pose, wait for the estimate of that stamp."""
        if self.relocalize is not None:
            self._call(self.relocalize, Empty.Request())
        res = self._call(self.reset_srv, ResetRobot.Request(random_pose=True))
        if self._first_reset:
            # Start-up race: the localization node may not be matched with the simulator's topics yet when
            # the first reset publishes. Then ask the simulator to publish the same data again (same stamp,
            # nothing simulated or drawn, so the run stays identical to the in-process driver); the mcl node
            # skips a pair it has processed already. Later resets never need this.
            self._first_reset = False
            for _ in range(10):
                obs = self._wait_stamp(conv.stamp_to_ns(res.stamp), res.pose, False, timeout=2.0)
                if obs is not None:
                    return obs
                self.node.get_logger().warning(
                    "no estimate for the first reset yet; asking the simulator to republish it"
                )
                self._call(self.republish, Trigger.Request())
        return self._wait_stamp(conv.stamp_to_ns(res.stamp), res.pose, False)

    def step(self, action: int) -> Observation:
        """execute_action, then wait for the estimate whose stamp equals the answered stamp."""
        res = self._call(self.execute, ExecuteAction.Request(action=int(action)))
        return self._wait_stamp(conv.stamp_to_ns(res.stamp), res.true_pose, bool(res.bumped))


class LearnerRun:
    """One session run by the node: its publishers, environment and heuristic client under the robot's namespace."""

    def __init__(self, node: "LearnerNode", name: str, algorithm: str, session: int, executor):
        self.node, self.name, self.algorithm, self.session = node, name, algorithm, int(session)
        self.port = port = RobotPort(node, name)
        timeout = float(node.p["timeout"])
        self.pub_step = port.publisher(LearningStep, "learning_step", LOSSLESS)
        self.pub_episode = port.publisher(EpisodeSummary, "episode_summary", RELIABLE)
        self.pub_policy = port.publisher(GreedyPolicy, "greedy_policy", RELIABLE)
        self.executor = executor
        self.rare_node = self.rare_executor = None
        rare = None
        if name:  # multi-robot: the once-per-episode clients live on a node of their own, spun by this session
            self.rare_node = rclpy.create_node(
                "learner", namespace="/" + name, context=node.context, start_parameter_services=False
            )
            self.rare_executor = SingleThreadedExecutor(context=node.context)
            self.rare_executor.add_node(self.rare_node)
            rare = (RobotPort(self.rare_node, ""), self.rare_executor)
        self.env = GraphEnvironment(
            node, executor, node.p["pose_topic"], node.p["relocalize_service"], timeout, port=port, rare=rare
        )
        rport, rexec = rare or (port, executor)
        self.build = rport.caller(BuildHeuristic, "build_heuristic", rexec, timeout)
        self._rare = rare
        self._learner = None
        self._last_step_ns = 0
        self.config = dataclasses.replace(node.config, algorithm=algorithm)

    def _publish_step(self, r):
        self.pub_step.publish(conv.step_msg(r))
        self._last_step_ns = int(r.stamp_ns)
        self.node.count(actions=1)
        every = self.node.policy_every
        if every and r.step % every == 0:
            self._publish_policy(r.algorithm, r.session, r.episode, r.step)
        self.node.report_progress(r.episode, r.step)

    def _publish_policy(self, algorithm: str, session: int, episode: int, step: int) -> None:
        """greedy_policy: argmax_a Q(s, a) per state and the per-cell driving direction (core.scene)."""
        if self._learner is None:
            return
        space = self.node.space
        self.pub_policy.publish(
            conv.greedy_policy_msg(
                greedy_actions(self._learner.q),
                greedy_directions(self._learner.q, space),
                space,
                algorithm,
                session,
                episode,
                step,
                self._last_step_ns,
            )
        )

    def _heuristic_from_node(self, structure):
        """pi^H from the heuristic node, built from this session's own records (one request, no polling)."""
        c = self.config
        request = BuildHeuristic.Request(
            visits=structure.visits.ravel().tolist(),
            moves=structure.moves.ravel().tolist(),
            failures=structure.failures.ravel().tolist(),
            stamp=conv.stamp_from_ns(self._last_step_ns),
            visit_threshold=float(c.visit_threshold),
            connectivity=int(c.heuristic_connectivity),
            tie_break=str(c.heuristic_tie_break),
        )
        try:
            self.build.wait_ready()
            res = self.build(request)
        except (ServiceTimeout, GraphTimeout) as exc:
            raise FatalError(f"{exc} (is the heuristic node running?)") from None
        if not res.success:
            self.node.get_logger().warning(f"{self.name or 'build_heuristic'}: {res.message}")
        return conv.heuristic_from_msg(res.heuristic, structure.space)

    def run(self) -> list[int]:
        """Run the session (its seeds as haql-robot's session ``session``); return the steps per episode."""
        node, p = self.node, self.node.p
        self.env.wait_ready()
        n_subs = int(p["wait_for_subscribers"])
        if n_subs > 0:
            try:
                wait_for_subscribers(self.pub_step, self.executor, n_subs, float(p["timeout"]))
                wait_for_subscribers(self.pub_episode, self.executor, n_subs, float(p["timeout"]))
            except GraphTimeout as exc:
                raise FatalError(str(exc)) from None
        lss, _, _ = robot_session_seeds(int(p["seed"]), self.session)
        ck = p["checkpoint"] or None
        if ck and self.name:
            ck = str(Path(ck).with_suffix("")) + f"_{self.name.replace('/', '_')}.npz"
        provider = self._heuristic_from_node if p["use_heuristic_node"] else None

        def on_episode(r):
            self.pub_episode.publish(conv.episode_msg(r, self.env.last_stamp_ns, node.goal))
            self._publish_policy(r.algorithm, r.session, r.episode, r.steps)
            node.count(episodes=1)
            node.report_progress(r.episode, r.steps, force=True)
            node.get_logger().info(
                f"{r.algorithm} session {r.session} episode {r.episode}: {r.steps} steps"
                f"{'' if r.reached_goal else ' (step cap)'}"
            )

        res = run_session(
            self.env,
            self.config,
            np.random.default_rng(lss),
            session=self.session,
            space=node.space,
            goal=node.goal,
            on_step=self._publish_step,
            on_episode=on_episode,
            heuristic_provider=provider,
            checkpoint=ck,
            resume=bool(p["resume"]),
            on_learner=lambda learner: setattr(self, "_learner", learner),
        )
        return res.steps.tolist()

    def close(self, in_main=None) -> None:
        """Deliver the last messages (acknowledged by every reliable subscriber), then destroy the entities.

        From a session thread the destruction goes through ``in_main`` (:class:`haql_ros.robots.MainThreadCalls`).
        """
        self.port.wait_acknowledged(10.0)
        (in_main or (lambda fn: fn()))(self.port.destroy)
        if self.rare_node is not None:  # spun by this thread only
            self.rare_executor.remove_node(self.rare_node)
            self.rare_node.destroy_node()
            self.rare_executor.shutdown(timeout_sec=0)

    def host_call(self, srv_type, host: str, request) -> None:
        """``/<host>/add_robot`` or ``remove_robot`` for this session (FatalError when refused)."""
        verb = "add_robot" if srv_type is AddRobot else "remove_robot"
        port, executor = self._rare
        caller = port.caller(srv_type, f"/{host}/{verb}", executor, float(self.node.p["timeout"]))
        try:
            caller.wait_ready()
            res = caller(request)
        except ServiceTimeout as exc:
            raise FatalError(f"{exc} (is the {host} node running with host_robots:=true?)") from None
        if not res.success:
            raise FatalError(f"{caller.client.srv_name}: {res.message}")


class LearnerNode(ConfigNode):
    """The learner node (see the module docstring); parameters = LearnerConfig fields + :data:`_EXTRA`."""

    def __init__(self):
        """Declare and validate parameters; the run starts in :meth:`run`."""
        super().__init__("learner")
        table = learner_node_parameters()
        self.p = declare_config(self, table, readme="src/haql_learner/README.md")
        try:
            self.config = build_config(LearnerConfig, table, self.p)
            self.space, self.goal = geometry_from_values(self.p)
            self.runs = parse_runs(self.p["runs"])
        except ValueError as exc:
            raise UsageError(str(exc).splitlines()[0]) from None
        self.concurrency = int(self.p["concurrency"])
        if self.runs and self.concurrency < 1:
            raise UsageError("parameter runs: needs concurrency >= 1 (sessions in flight)")
        self.policy_every = int(self.p["greedy_policy_every"])
        self._progress = str(self.p["progress_file"])
        self._progress_t = 0.0
        self._lock = threading.Lock()
        self._episodes_done = 0
        self._actions = 0
        self._runs_done = 0
        self._in_flight: list[str] = []
        self._last_progress = (0, 0)
        self.executor_ = SingleThreadedExecutor(context=self.context)
        self.executor_.add_node(self)
        self.single = None
        if not self.runs:  # one session in the node's namespace, driven from the main thread
            self.single = LearnerRun(self, "", self.config.algorithm, int(self.p["session"]), self.executor_)

    # ------------------------------------------------------------------------------------ progress
    def count(self, actions: int = 0, episodes: int = 0, runs: int = 0) -> None:
        """Add to the run's counters (thread-safe)."""
        with self._lock:
            self._actions += actions
            self._episodes_done += episodes
            self._runs_done += runs

    def report_progress(self, episode: int, step: int, force: bool = False) -> None:
        """Keep the progress file (at most 4 times a second): ``episode step episodes_done actions``.

        In multi-robot mode the line ends with ``runs_done``, and a second line names the sessions in flight.
        """
        self._last_progress = (episode, step)
        if not self._progress or (not force and time.monotonic() - self._progress_t <= 0.25):
            return
        self._progress_t = time.monotonic()
        with self._lock:
            fields = [episode, step, self._episodes_done, self._actions] + ([self._runs_done] if self.runs else [])
            flying = " ".join(self._in_flight)
        tmp = f"{self._progress}.{threading.get_ident()}.tmp"
        try:
            with open(tmp, "w") as f:
                f.write(" ".join(map(str, fields)) + "\n" + (flying + "\n" if self.runs else ""))
            os.replace(tmp, self._progress)
        except OSError:
            self._progress = ""  # progress is a convenience: never fail the run for it

    # ------------------------------------------------------------------------------------ runs
    def run(self) -> dict:
        """Run the session (or, with ``runs``, every run, ``concurrency`` at a time); returns a summary."""
        if self.single is not None:
            steps = self.single.run()
            # Let reliable subscribers (recorder) drain the last messages before exiting.
            t_end = time.monotonic() + 0.5
            while time.monotonic() < t_end:
                self.executor_.spin_once(timeout_sec=0.05)
            print(f"learner: done, steps per episode {steps}", flush=True)
            return {"steps": steps}
        return self._run_many()

    def _run_many(self) -> dict:
        """Host every run under its namespace, ``concurrency`` threads at a time; this thread spins the node."""
        hosts = [h for h in self.p["robot_hosts"] if h]
        timeout = float(self.p["timeout"])
        try:  # every host is up before the first session starts (the sessions make their own clients)
            for h in hosts:
                ServiceCaller(self, AddRobot, f"/{h}/add_robot", self.executor_, timeout).wait_ready()
        except ServiceTimeout as exc:
            raise FatalError(f"{exc} (are the nodes running with host_robots:=true?)") from None
        queue = list(self.runs)
        in_main = MainThreadCalls(self)
        results: dict[str, list[int]] = {}
        errors: list[str] = []
        waiters: list[ThreadWaiter] = []
        qlock = threading.Lock()

        def worker() -> None:
            while not errors:
                with qlock:
                    if not queue:
                        return
                    alg, k = queue.pop(0)
                name = run_name(alg, k)
                _, sim_seed, mcl_seed = robot_session_seeds(int(self.p["seed"]), k)
                seeds = {"simulator": sim_seed, "mcl": mcl_seed}
                waiter = ThreadWaiter()
                with qlock:
                    waiters.append(waiter)
                with self._lock:
                    self._in_flight.append(name)
                run = None
                added = []
                try:
                    run = in_main(functools.partial(LearnerRun, self, name, alg, k, waiter))
                    for h in hosts:  # localization before the simulator: it listens before the first reading
                        run.host_call(AddRobot, h, AddRobot.Request(name=name, seed=int(seeds.get(h, 0))))
                        added.append(h)
                    results[name] = run.run()
                    self.count(runs=1)
                    self.get_logger().info(f"{name}: done, steps per episode {results[name]}")
                except WaitCancelled:
                    return
                except Exception as exc:  # noqa: BLE001 - reported with the session's name, run stopped
                    errors.append(f"{name}: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}")
                    return
                finally:
                    if run is not None:
                        if not errors:
                            for h in added:
                                try:
                                    run.host_call(RemoveRobot, h, RemoveRobot.Request(name=name))
                                except Exception as exc:  # noqa: BLE001 - reported with the session's name
                                    errors.append(f"{name}: {exc}")
                        try:
                            run.close(in_main)
                        except Exception:  # noqa: BLE001 - stopping anyway
                            pass
                    with qlock:
                        waiters.remove(waiter)
                    with self._lock:
                        self._in_flight.remove(name)

        # The spinning thread must get the GIL back as soon as rcl_wait returns: with the default 5 ms switch
        # interval a session thread's Python work would hold every wake-up back by up to 5 ms.
        sys.setswitchinterval(SWITCH_INTERVAL)
        threads = [
            threading.Thread(target=worker, name=f"session{i}", daemon=True)
            for i in range(min(self.concurrency, len(queue)))
        ]
        for t in threads:
            t.start()
        try:
            while any(t.is_alive() for t in threads):
                self.executor_.spin_once(timeout_sec=0.05)
                if errors:
                    break
        finally:
            if errors or any(t.is_alive() for t in threads):
                with qlock:
                    for w in waiters:
                        w.cancel("the run is stopping")
                for t in threads:
                    t.join(timeout=5.0)
        if errors:
            raise FatalError(errors[0])
        self.report_progress(*self._last_progress, force=True)
        print(f"learner: done, {len(results)} sessions", flush=True)
        return {"steps": results}


def run_name(algorithm: str, session: int) -> str:
    """Namespace of a session run in multi-robot mode: ``haql/s07``."""
    return f"{algorithm}/s{int(session):02d}"


def parse_runs(values) -> list[tuple[str, int]]:
    """``["haql:0", "q:0", ...]`` -> ``[("haql", 0), ("q", 0), ...]`` (ValueError on a malformed entry)."""
    runs = []
    for v in values:
        if not v:
            continue
        alg, sep, k = str(v).partition(":")
        if not sep or alg not in ("q", "haql") or not k.isdigit():
            raise ValueError(f"parameter runs: {v!r} is not ALGORITHM:SESSION (e.g. haql:0)")
        runs.append((alg, int(k)))
    if len(set(runs)) != len(runs):
        raise ValueError("parameter runs: a session is listed twice")
    return runs


main = main_wrapper(LearnerNode, name="learner", loop=True)
entry = main  # console_scripts target (setup.py)


if __name__ == "__main__":
    entry()
