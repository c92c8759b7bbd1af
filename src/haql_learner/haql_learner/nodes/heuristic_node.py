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
  subscribers (a timer checks; nothing sleeps), so a recorder started with the graph never misses them;
* with ``host_robots`` it serves many robots, each added by ``add_robot`` under its namespace
  (``<name>/build_heuristic``, ``<name>/heuristic``; :mod:`haql_ros.robots`).
"""

from __future__ import annotations

import numpy as np
from haql_core.params import Param
from haql_ros.node_main import UsageError, main_wrapper
from haql_ros.params import ConfigNode, declare_config
from haql_ros.qos import LATCHED
from haql_ros.robots import HOST_PARAMETERS, RobotHost, RobotPort, offer_when_matched
from nav_msgs.msg import OccupancyGrid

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
}


class HeuristicRobot:
    """The heuristic of one robot: ``build_heuristic`` / ``query_heuristic`` and its latched topics."""

    def __init__(self, node: "HeuristicNode", name: str):
        self.node = node
        self.heuristic = None
        self.port = port = RobotPort(node, name)
        self.pub_visits = port.publisher(OccupancyGrid, "structure/visits", LATCHED)
        self.pub_sketch = port.publisher(OccupancyGrid, "structure/sketch", LATCHED)
        self.pub_heuristic = port.publisher(Heuristic, "heuristic", LATCHED)

        def offer() -> None:
            port.service(BuildHeuristic, "build_heuristic", lambda q, r: node.on_build(self, q, r))
            port.service(QueryHeuristic, "query_heuristic", lambda q, r: node.on_query(self, q, r))

        offer_when_matched(node, port, int(node.p["wait_for_subscribers"]), offer)

    def close(self) -> None:
        """Deliver the last messages, destroy the robot's entities."""
        self.port.close()


class HeuristicNode(ConfigNode):
    """The heuristic node (see the module docstring)."""

    def __init__(self):
        """Parameters; one robot (or, with host_robots, add_robot); services once the topics have subscribers."""
        super().__init__("heuristic")
        table = {**_PARAMS, **HOST_PARAMETERS, **geometry_parameters()}
        self.p = declare_config(self, table, readme="src/haql_learner/README.md")
        try:
            self.space, self.goal = geometry_from_values(self.p)
        except ValueError as exc:
            raise UsageError(f"parameter {str(exc).splitlines()[0]}") from None
        self.host = None
        self.robot = None
        if bool(self.p["host_robots"]):
            self.host = RobotHost(self, lambda name, seed: HeuristicRobot(self, name))
        else:
            self.robot = HeuristicRobot(self, "")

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

    def on_build(self, robot: HeuristicRobot, request, response):
        """``build_heuristic`` of ``robot``: pi^H from the request's records, published latched and returned."""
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
        robot.heuristic = h
        stamp = conv.stamp_to_ns(request.stamp)
        msg = conv.heuristic_msg(h, float(self.p["eta"]), stamp)
        robot.pub_visits.publish(conv.grid_msg(structure.visits, self.space, stamp))
        robot.pub_sketch.publish(conv.grid_msg(h.sketch.astype(float), self.space, stamp))
        robot.pub_heuristic.publish(msg)
        reached = h.defined_cells - len(h.goal_cells)
        response.success = reached > 0
        response.message = (
            f"heuristic defined in {h.defined_cells} cells (threshold {thr:g}, {int(h.sketch.sum())} sketch cells)"
            if reached > 0
            else "the sketch does not connect to any goal cell: heuristic empty"
        )
        response.heuristic = msg
        return response

    def on_query(self, robot: HeuristicRobot, request, response):
        """``query_heuristic`` of ``robot``: pi^H(s) of its last heuristic."""
        s = int(request.state)
        h = robot.heuristic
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
