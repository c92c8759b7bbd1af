"""ROS 2 node ``heuristic`` (``ros2 run haql_learner heuristic``): Heuristics from Exploration over the graph.

A thin wrapper around :func:`~haql_learner.core.heuristic.build_robot_heuristic` (Bianchi et al. (2008),
Sec. 4, 6.3):

* ``build_heuristic`` (haql_msgs/BuildHeuristic) carries the learner's own Structure from Exploration records
  (visits, moves, bump records), so the node builds pi^H from exactly the records the in-process driver uses,
  with no second copy of the structure, no polling and nothing to restore on resume; it returns pi^H and
  publishes it latched on ``heuristic`` (haql_msgs/Heuristic), with the visit map (``structure/visits``) and
  the thresholded sketch (``structure/sketch``) as nav_msgs/OccupancyGrid (for the bag, Foxglove and RViz);
* ``query_heuristic`` (haql_msgs/QueryHeuristic) answers pi^H(s) of the last built heuristic;
* with ``wait_for_subscribers`` N the service is offered only once each of the three latched topics has N
  subscribers (a timer checks; nothing sleeps), so a recorder started with the graph never misses them.
"""

from __future__ import annotations

import time

import numpy as np
from haql_core.params import Param
from haql_ros.node_main import UsageError, main_wrapper
from haql_ros.params import ConfigNode, declare_config
from haql_ros.qos import LATCHED
from nav_msgs.msg import OccupancyGrid
from rclpy.clock import Clock, ClockType

from haql_msgs.msg import Heuristic
from haql_msgs.srv import BuildHeuristic, QueryHeuristic

from . import conversions as conv
from ..core.heuristic import CONNECTIVITIES, NO_ACTION, TIE_BREAKS, build_robot_heuristic
from ..core.state import geometry_from_values, geometry_parameters
from ..core.structure import StructureFromExploration

__all__ = ["HeuristicNode", "main"]

_PARAMS = {
    "visit_threshold": Param(2.0, "minimum visits of a sketch cell when the request gives none (Fig 21)", 0.0, 1e9),
    "min_moves": Param(
        1, "minimum observed moves between two sketch cells for the heuristic to cross their border", 0, 10**9
    ),
    "connectivity": Param(
        8,
        "Heuristic Backpropagation over 4 (the paper's side moves) or 8 neighbours "
        "(corner-safe diagonals at cost sqrt(2)) when the request gives none",
        choices=CONNECTIVITIES,
    ),
    "tie_break": Param(
        "wall",
        "equally short routes when the request gives none: 'order' (fixed direction order, "
        "the paper) or 'wall' (fewest bump records first)",
        choices=TIE_BREAKS,
    ),
    "eta": Param(5.0, "eta of Eq. (12), reported in the Heuristic message (the learner applies it)", 0.0, 1e6),
    "wait_for_subscribers": Param(
        0,
        "offer build_heuristic only once `structure/visits`, `structure/sketch` and "
        "`heuristic` each have this many subscribers (at most 10 s; the launcher sets 1: "
        "the recorder)",
        0,
        1000,
    ),
}

_SUBSCRIBER_WAIT = 10.0
"""Seconds the node waits for ``wait_for_subscribers`` before offering its service anyway (with a warning)."""


class HeuristicNode(ConfigNode):
    """The heuristic node (see the module docstring)."""

    def __init__(self):
        """Parameters, topics; the services once the latched topics have their subscribers."""
        super().__init__("heuristic")
        self.p = declare_config(self, {**_PARAMS, **geometry_parameters()}, readme="src/haql_learner/README.md")
        try:
            self.space, self.goal = geometry_from_values(self.p)
        except ValueError as exc:
            raise UsageError(f"parameter {str(exc).splitlines()[0]}") from None
        self.heuristic = None
        self.pub_visits = self.create_publisher(OccupancyGrid, "structure/visits", LATCHED)
        self.pub_sketch = self.create_publisher(OccupancyGrid, "structure/sketch", LATCHED)
        self.pub_heuristic = self.create_publisher(Heuristic, "heuristic", LATCHED)
        self._offer_by = time.monotonic() + _SUBSCRIBER_WAIT
        self._timer = None
        if int(self.p["wait_for_subscribers"]) > 0:
            # steady clock: with use_sim_time the ROS clock stands still until the first action
            steady = Clock(clock_type=ClockType.STEADY_TIME)
            self._timer = self.create_timer(0.02, self._offer_when_subscribed, clock=steady)
        else:
            self._offer()

    def _offer(self) -> None:
        self.create_service(BuildHeuristic, "build_heuristic", self._on_build)
        self.create_service(QueryHeuristic, "query_heuristic", self._on_query)

    def _offer_when_subscribed(self) -> None:
        """Timer: offer the services once every latched publisher has ``wait_for_subscribers`` subscribers."""
        n = int(self.p["wait_for_subscribers"])
        ready = min(p.get_subscription_count() for p in (self.pub_visits, self.pub_sketch, self.pub_heuristic)) >= n
        if not ready and time.monotonic() < self._offer_by:
            return
        if not ready:
            self.get_logger().warning(
                f"offering build_heuristic with fewer than {n} subscribers on its topics after {_SUBSCRIBER_WAIT:g} s"
            )
        self.destroy_timer(self._timer)
        self._offer()

    def _structure(self, request) -> StructureFromExploration:
        """The request's records as a StructureFromExploration of this node's state grid (ValueError if mis-sized)."""
        st = StructureFromExploration(self.space)
        for name in ("visits", "moves", "failures"):
            want = getattr(st, name)
            got = np.asarray(getattr(request, name), dtype=np.int64)
            if got.size != want.size:
                raise ValueError(
                    f"{name} has {got.size} values, the state grid needs {want.size} "
                    f"({' x '.join(map(str, want.shape))})"
                )
            setattr(st, name, got.reshape(want.shape))
        return st

    def _on_build(self, request, response):
        thr = float(request.visit_threshold) if request.visit_threshold > 0 else float(self.p["visit_threshold"])
        conn = int(request.connectivity) or int(self.p["connectivity"])
        tie = str(request.tie_break) or str(self.p["tie_break"])
        try:
            structure = self._structure(request)
            h = build_robot_heuristic(structure, self.goal, thr, int(self.p["min_moves"]), conn, tie)
        except ValueError as exc:
            response.success = False
            response.message = f"build_heuristic: {exc}"
            return response
        self.heuristic = h
        stamp = conv.stamp_to_ns(request.stamp)
        msg = conv.heuristic_msg(h, float(self.p["eta"]), stamp)
        self.pub_visits.publish(conv.grid_msg(structure.visits, self.space, stamp))
        self.pub_sketch.publish(conv.grid_msg(h.sketch.astype(float), self.space, stamp))
        self.pub_heuristic.publish(msg)
        reached = h.defined_cells - len(h.goal_cells)
        response.success = reached > 0
        response.message = (
            f"heuristic defined in {h.defined_cells} cells (threshold {thr:g}, {int(h.sketch.sum())} sketch cells)"
            if reached > 0
            else "the sketch does not connect to any goal cell: heuristic empty"
        )
        response.heuristic = msg
        return response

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
