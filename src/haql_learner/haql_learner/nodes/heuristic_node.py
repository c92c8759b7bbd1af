"""ROS 2 node ``heuristic`` (``ros2 run haql_learner heuristic``): Heuristics from Exploration over the graph.

A thin wrapper around :class:`~haql_learner.core.structure.StructureFromExploration` and
:func:`~haql_learner.core.heuristic.build_robot_heuristic` (Bianchi et al. (2008), Sec. 4, 6.3):

* subscribes to the pose estimates (``mcl_pose``) and to ``learning_step`` (the action and ``bumped`` of each
  step, whose stamp is the stamp of the estimate after it); it feeds the same records as the in-process
  driver: the reset estimate starts an episode (a visit), every step's estimate is a visit plus a move or a
  failure record;
* publishes the visit map (``structure/visits``) every ``publish_every`` steps and the thresholded sketch
  (``structure/sketch``) as nav_msgs/OccupancyGrid (scaled 0-100, for Foxglove/RViz);
* ``build_heuristic`` requests carry the number of steps the learner has published (``expected_steps``); until
  the node has recorded that many it builds nothing and answers ``recorded_steps`` (the learner asks again),
  so the heuristic is built from exactly the same records as in-process;
* with ``resume`` it starts from the structure records (visits, moves, failures) of the learner's
  ``checkpoint``, so a session restarted from that checkpoint (learner and heuristic node both restarted)
  builds its heuristic from the same records as an uninterrupted run;
* messages are taken in batches (``batch_period``): the poses queued at a wake-up first, then the steps in
  order, which is the order the records need;
* ``build_heuristic`` (haql_msgs/BuildHeuristic) builds and returns pi^H, also published latched on
  ``heuristic`` (haql_msgs/Heuristic); ``query_heuristic`` (haql_msgs/QueryHeuristic) answers pi^H(s).
"""

from __future__ import annotations

import bisect
import time
import zipfile
from pathlib import Path

import numpy as np

from geometry_msgs.msg import PoseWithCovarianceStamped
from haql_ros.intake import take_queued
from haql_core.params import Param
from haql_core.robot import MacroAction
from haql_ros.node_main import UsageError, main_wrapper
from haql_ros.params import declare_config
from haql_ros.qos import LATCHED, LOSSLESS
from nav_msgs.msg import OccupancyGrid
from rclpy.duration import Duration
from rclpy.node import Node

from haql_msgs.msg import Heuristic, LearningStep
from haql_msgs.srv import BuildHeuristic, QueryHeuristic

from . import conversions as conv
from ..core.heuristic import CONNECTIVITIES, NO_ACTION, TIE_BREAKS, build_robot_heuristic
from ..core.state import geometry_from_values, geometry_parameters
from ..core.structure import StructureFromExploration

__all__ = ["HeuristicNode", "main"]

_PARAMS = {
    "visit_threshold": Param(2.0, "minimum visits of a sketch cell when the request gives none (Fig 21)", 0.0, 1e9),
    "min_moves": Param(1, "minimum observed moves between two sketch cells for the heuristic to cross their border",
                       0, 10**9),
    "connectivity": Param(8, "Heuristic Backpropagation over 4 (the paper's side moves) or 8 neighbours "
                          "(corner-safe diagonals at cost sqrt(2)) when the request gives none",
                          choices=CONNECTIVITIES),
    "tie_break": Param("wall", "equally short routes when the request gives none: 'order' (fixed direction order, "
                       "the paper) or 'wall' (fewest bump records first)", choices=TIE_BREAKS),
    "eta": Param(5.0, "eta of Eq. (12), reported in the Heuristic message (the learner applies it)", 0.0, 1e6),
    "pose_topic": Param("mcl_pose", "pose estimate topic (geometry_msgs/PoseWithCovarianceStamped)"),
    "publish_every": Param(100, "publish the visit map every this many steps (0 = only on build)", 0, 10**9),
    "checkpoint": Param("", "the learner's Q-table checkpoint (.npz); with `resume` the records start from its "
                        "arrays"),
    "resume": Param(False, "start from the structure records of `checkpoint` if it exists"),
    "wait_for_subscribers": Param(0, "before publishing a built heuristic, wait (up to 10 s) until "
                                  "`structure/visits`, `structure/sketch` and `heuristic` each have this many "
                                  "subscribers, and after it until they acknowledged it (the launcher sets 1: the "
                                  "recorder)", 0, 1000),
    "batch_period": Param(0.01, "s to wait after a message wakes the node before taking every queued pose and step "
                          "(one wake-up per batch instead of two per action; 0 = no wait)", 0.0, 1.0),
}


class HeuristicNode(Node):
    """The heuristic node (see the module docstring)."""

    def __init__(self):
        """Parameters, records, topics and services."""
        super().__init__("heuristic")
        self.p = declare_config(self, {**_PARAMS, **geometry_parameters()}, readme="src/haql_learner/README.md")
        try:
            self.space, self.goal = geometry_from_values(self.p)
        except ValueError as exc:
            raise UsageError(f"parameter {str(exc).splitlines()[0]}") from None
        self.structure = StructureFromExploration(self.space)
        if self.p["resume"] and self.p["checkpoint"] and Path(self.p["checkpoint"]).exists():
            self._restore(Path(self.p["checkpoint"]))
        self.heuristic = None
        self._stamps: list[int] = []
        self._poses: list[tuple] = []
        self._theta = None
        self._last_stamp = 0
        self._steps = 0
        self.pub_visits = self.create_publisher(OccupancyGrid, "structure/visits", LATCHED)
        self.pub_sketch = self.create_publisher(OccupancyGrid, "structure/sketch", LATCHED)
        self.pub_heuristic = self.create_publisher(Heuristic, "heuristic", LATCHED)
        self.sub_pose = self.create_subscription(PoseWithCovarianceStamped, self.p["pose_topic"],
                                                 lambda m: self._intake([m], []), LOSSLESS)
        self.sub_step = self.create_subscription(LearningStep, "learning_step", lambda m: self._intake([], [m]),
                                                 LOSSLESS)
        self.create_service(BuildHeuristic, "build_heuristic", self._on_build)
        self.create_service(QueryHeuristic, "query_heuristic", self._on_query)

    def _restore(self, path: Path) -> None:
        from ..core.learner import TabularLearner

        try:
            _, extra, arrays = TabularLearner.load(path)
            st = self.structure
            for name in ("visits", "moves", "failures"):
                a = arrays[name]
                if a.shape != getattr(st, name).shape:
                    raise ValueError(f"{name} has shape {a.shape}, the state grid needs {getattr(st, name).shape}")
                setattr(st, name, a.astype(np.int64))
        except (OSError, EOFError, KeyError, ValueError, zipfile.BadZipFile) as exc:
            raise UsageError(f"checkpoint {path}: {str(exc).splitlines()[0]}") from None
        self.get_logger().info(f"structure records restored from {path} ({len(extra.get('episodes', []))} episodes, "
                               f"{int(st.visits.sum())} visits)")

    def _intake(self, poses: list, steps: list) -> None:
        """Wait ``batch_period``, take every queued pose and step, record the poses first, then the steps."""
        if self.p["batch_period"] > 0:
            time.sleep(float(self.p["batch_period"]))
        for msg in [*poses, *(m for m, _ in take_queued(self.sub_pose))]:
            self._on_pose(msg)
        for msg in [*steps, *(m for m, _ in take_queued(self.sub_step))]:
            self._on_step(msg)

    def _on_pose(self, msg):
        t = conv.stamp_to_ns(msg.header.stamp)
        i = bisect.bisect(self._stamps, t)
        self._stamps.insert(i, t)
        self._poses.insert(i, conv.pose_from_msg(msg))
        if len(self._stamps) > 20000:
            del self._stamps[:10000]
            del self._poses[:10000]

    def _on_step(self, msg):
        t = conv.stamp_to_ns(msg.header.stamp)
        self._last_stamp = t
        if msg.step == 1:  # the estimate just before this step is the reset estimate of the episode
            i = bisect.bisect_left(self._stamps, t) - 1
            if i >= 0:
                x, y, th = self._poses[i]
                self.structure.start_episode(x, y)
                self._theta = th
        e = msg.estimate
        self.structure.observe(e.x, e.y, self._theta, MacroAction(int(msg.action)).translation, bool(msg.bumped))
        self._theta = e.theta
        self._steps += 1
        n = int(self.p["publish_every"])
        if n > 0 and self._steps % n == 0:
            self.pub_visits.publish(conv.grid_msg(self.structure.visits, self.space, t))

    def _on_build(self, request, response):
        response.recorded_steps = self._steps
        if self._steps < int(request.expected_steps):
            response.success = False
            response.message = f"recorded {self._steps} of {request.expected_steps} steps so far"
            return response
        thr = float(request.visit_threshold) if request.visit_threshold > 0 else float(self.p["visit_threshold"])
        conn = int(request.connectivity) or int(self.p["connectivity"])
        tie = str(request.tie_break) or str(self.p["tie_break"])
        try:
            h = build_robot_heuristic(self.structure, self.goal, thr, int(self.p["min_moves"]), conn, tie)
        except ValueError as exc:
            response.success = False
            response.message = f"build_heuristic: {exc}"
            return response
        self.heuristic = h
        msg = conv.heuristic_msg(h, float(self.p["eta"]), self._last_stamp)
        latched = (self.pub_visits, self.pub_sketch, self.pub_heuristic)
        self._await_subscribers(latched)
        self.pub_visits.publish(conv.grid_msg(self.structure.visits, self.space, self._last_stamp))
        self.pub_sketch.publish(conv.grid_msg(h.sketch.astype(float), self.space, self._last_stamp))
        self.pub_heuristic.publish(msg)
        self._await_acknowledged(latched)
        reached = h.defined_cells - len(h.goal_cells)
        response.success = reached > 0
        response.message = (f"heuristic defined in {h.defined_cells} cells (threshold {thr:g}, "
                            f"{int(h.sketch.sum())} sketch cells)" if reached > 0 else
                            "the sketch does not connect to any goal cell: heuristic empty")
        response.heuristic = msg
        return response

    def _await_subscribers(self, publishers, timeout: float = 10.0) -> None:
        """Wait until every publisher has ``wait_for_subscribers`` subscribers.

        The recorder must not miss the heuristic: the node may be stopped soon after publishing it, before a
        subscriber discovered late got it.
        """
        n = int(self.p["wait_for_subscribers"])
        deadline = time.monotonic() + timeout
        while n > 0 and min(p.get_subscription_count() for p in publishers) < n:
            if time.monotonic() > deadline:
                self.get_logger().warning(f"publishing the heuristic with fewer than {n} subscribers "
                                          f"after {timeout:g} s")
                return
            time.sleep(0.01)

    def _await_acknowledged(self, publishers, timeout: float = 10.0) -> None:
        """With ``wait_for_subscribers``, wait until every matched subscriber acknowledged what was published."""
        if int(self.p["wait_for_subscribers"]) > 0:
            for p in publishers:
                if not p.wait_for_all_acked(Duration(seconds=timeout)):
                    self.get_logger().warning(f"{p.topic_name}: not acknowledged by every subscriber "
                                              f"within {timeout:g} s")

    def _on_query(self, request, response):
        s = int(request.state)
        h = self.heuristic
        if h is None or not 0 <= s < self.space.n_states or h.action(s) == NO_ACTION:
            response.defined = False
            return response
        cell, _ = self.space.decode(s)
        response.defined = True
        response.action = int(h.action(s))
        response.direction = float(h.direction.flat[cell])
        return response


main = main_wrapper(HeuristicNode, name="heuristic")


if __name__ == "__main__":
    main()
