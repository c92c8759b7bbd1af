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

Reference page: ``src/haql_learner/README.md`` (parameters, topics, services).
"""

from __future__ import annotations

import os
import time

import numpy as np
from geometry_msgs.msg import PoseWithCovarianceStamped
from haql_ros.graph import GraphTimeout, wait_for_publishers, wait_for_subscribers
from haql_core.params import Param, build_config
from haql_ros.node_main import FatalError, UsageError, main_wrapper
from haql_ros.params import ConfigNode, declare_config
from haql_ros.qos import LOSSLESS, RELIABLE
from haql_ros.service import ServiceCaller, ServiceTimeout
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_srvs.srv import Empty, Trigger

from haql_msgs.msg import EpisodeSummary, GreedyPolicy, LearningStep
from haql_msgs.srv import BuildHeuristic, ExecuteAction, ResetRobot

from . import conversions as conv
from ..core.environment import Observation
from ..core.learner import LearnerConfig, learner_parameters
from ..core.scene import greedy_actions, greedy_directions
from ..core.session import run_session
from ..core.state import geometry_from_values, geometry_parameters

__all__ = ["GraphEnvironment", "LearnerNode", "main"]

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
    "timeout": Param(
        30.0, "seconds to wait for a service answer or a matching message before failing", 0.0, 86400.0, lo_open=True
    ),
}


def learner_node_parameters() -> dict:
    """Every parameter of the learner node: LearnerConfig fields, :data:`_EXTRA`, the state grid and goal."""
    return {**learner_parameters(), **_EXTRA, **geometry_parameters()}


class GraphEnvironment:
    """RobotEnvironment over the ROS graph (simulator services + localization topic)."""

    def __init__(self, node: Node, executor, pose_topic: str, relocalize: str, timeout: float):
        """Create clients and subscriptions on ``node`` (spun by ``executor``)."""
        self.node, self.executor, self.timeout = node, executor, timeout
        self._poses: dict[int, tuple] = {}
        self.sub_pose = node.create_subscription(PoseWithCovarianceStamped, pose_topic, self._on_pose, LOSSLESS)
        self._first_reset = True
        self.execute = ServiceCaller(node, ExecuteAction, "execute_action", executor, timeout)
        self.reset_srv = ServiceCaller(node, ResetRobot, "reset", executor, timeout)
        self.republish = ServiceCaller(node, Trigger, "republish", executor, timeout)
        self.relocalize = ServiceCaller(node, Empty, relocalize, executor, timeout) if relocalize else None
        self.pose_topic = pose_topic
        self.last_stamp_ns = 0

    def _on_pose(self, msg):
        self._poses[conv.stamp_to_ns(msg.header.stamp)] = conv.pose_from_msg(msg)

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
        for k in [k for k in self._poses if k < stamp_ns]:  # anything older is stale for good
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


class LearnerNode(ConfigNode):
    """The learner node (see the module docstring); parameters = LearnerConfig fields + :data:`_EXTRA`."""

    def __init__(self):
        """Declare and validate parameters, create publishers; the run starts in :meth:`run`."""
        super().__init__("learner")
        table = learner_node_parameters()
        self.p = declare_config(self, table, readme="src/haql_learner/README.md")
        try:
            self.config = build_config(LearnerConfig, table, self.p)
            self.space, self.goal = geometry_from_values(self.p)
        except ValueError as exc:
            raise UsageError(str(exc).splitlines()[0]) from None
        self.pub_step = self.create_publisher(LearningStep, "learning_step", LOSSLESS)
        self.pub_episode = self.create_publisher(EpisodeSummary, "episode_summary", RELIABLE)
        self.pub_policy = self.create_publisher(GreedyPolicy, "greedy_policy", RELIABLE)
        self._learner = None
        self._policy_every = int(self.p["greedy_policy_every"])
        self._progress = str(self.p["progress_file"])
        self._progress_t = 0.0
        self._episodes_done = 0
        self._actions = 0
        self.executor_ = SingleThreadedExecutor(context=self.context)
        self.executor_.add_node(self)
        self.env = GraphEnvironment(
            self, self.executor_, self.p["pose_topic"], self.p["relocalize_service"], float(self.p["timeout"])
        )
        self._last_step_ns = 0
        self.build = ServiceCaller(self, BuildHeuristic, "build_heuristic", self.executor_, float(self.p["timeout"]))

    def _publish_step(self, r):
        self.pub_step.publish(conv.step_msg(r))
        self._last_step_ns = int(r.stamp_ns)
        self._actions += 1
        if self._policy_every and r.step % self._policy_every == 0:
            self._publish_policy(r.algorithm, r.session, r.episode, r.step)
        if self._progress and time.monotonic() - self._progress_t > 0.25:
            self._write_progress(r.episode, r.step)

    def _publish_policy(self, algorithm: str, session: int, episode: int, step: int) -> None:
        """greedy_policy: argmax_a Q(s, a) per state and the per-cell driving direction (core.scene)."""
        if self._learner is None:
            return
        self.pub_policy.publish(
            conv.greedy_policy_msg(
                greedy_actions(self._learner.q),
                greedy_directions(self._learner.q, self.space),
                self.space,
                algorithm,
                session,
                episode,
                step,
                self._last_step_ns,
            )
        )

    def _write_progress(self, episode: int, step: int) -> None:
        """One line 'episode step episodes_done actions', replaced atomically (never half-written)."""
        self._progress_t = time.monotonic()
        tmp = f"{self._progress}.tmp"
        try:
            with open(tmp, "w") as f:
                f.write(f"{episode} {step} {self._episodes_done} {self._actions}\n")
            os.replace(tmp, self._progress)
        except OSError:
            self._progress = ""  # progress is a convenience: never fail the run for it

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
            self.get_logger().warning(f"build_heuristic: {res.message}")
        return conv.heuristic_from_msg(res.heuristic, structure.space)

    def run(self) -> dict:
        """Run the session; returns a summary."""
        from ..core.session import robot_session_seeds

        self.env.wait_ready()
        n_subs = int(self.p["wait_for_subscribers"])
        if n_subs > 0:
            try:
                wait_for_subscribers(self.pub_step, self.executor_, n_subs, float(self.p["timeout"]))
                wait_for_subscribers(self.pub_episode, self.executor_, n_subs, float(self.p["timeout"]))
            except GraphTimeout as exc:
                raise FatalError(str(exc)) from None
        lss, _, _ = robot_session_seeds(int(self.p["seed"]), int(self.p["session"]))
        ck = self.p["checkpoint"] or None
        provider = self._heuristic_from_node if self.p["use_heuristic_node"] else None

        def on_episode(r):
            self.pub_episode.publish(conv.episode_msg(r, self.env.last_stamp_ns, self.goal))
            self._publish_policy(r.algorithm, r.session, r.episode, r.steps)
            self._episodes_done += 1
            if self._progress:
                self._write_progress(r.episode, r.steps)
            self.get_logger().info(
                f"{r.algorithm} session {r.session} episode {r.episode}: {r.steps} steps"
                f"{'' if r.reached_goal else ' (step cap)'}"
            )

        res = run_session(
            self.env,
            self.config,
            np.random.default_rng(lss),
            session=int(self.p["session"]),
            space=self.space,
            goal=self.goal,
            on_step=self._publish_step,
            on_episode=on_episode,
            heuristic_provider=provider,
            checkpoint=ck,
            resume=bool(self.p["resume"]),
            on_learner=lambda learner: setattr(self, "_learner", learner),
        )
        # Let reliable subscribers (recorder) drain the last messages before exiting.
        t_end = time.monotonic() + 0.5
        while time.monotonic() < t_end:
            self.executor_.spin_once(timeout_sec=0.05)
        print(f"learner: done, steps per episode {res.steps.tolist()}", flush=True)
        return {"steps": res.steps.tolist()}


main = main_wrapper(LearnerNode, name="learner", loop=True)
entry = main  # console_scripts target (setup.py)


if __name__ == "__main__":
    entry()
