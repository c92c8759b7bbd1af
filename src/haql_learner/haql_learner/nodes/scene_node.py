"""ROS 2 node ``scene`` (``ros2 run haql_learner scene``): the run as visualization_msgs/MarkerArray topics.

A thin wrapper around :mod:`haql_learner.core.scene`: from the data the graph already publishes it draws

==================== =============================================================== =======================
topic                what                                                            frame
==================== =============================================================== =======================
``scene/walls``      occupied cells of ``map`` (one CUBE_LIST)                       ``map``
``scene/robot``      body outline at the estimate and at the ground truth             ``base_link``,
                     (``frame_locked``: placed by TF)                                ``base_link_truth``
``scene/sonar``      the cones of the last ``sonar`` reading, as they fired           ``base_link``
``scene/heuristic``  one ARROW per cell of the last ``heuristic`` (id = cell index)   ``map``
``scene/policy``     one ARROW per cell of the last ``greedy_policy``                 ``map``
``scene/path``       the estimates of the current episode (``learning_step``) and     ``map``
                     the goal region of ``episode_summary``
==================== =============================================================== =======================

It never joins the lockstep loop: its subscriptions belong to an inner node that no executor spins, and a
timer (``rate`` Hz, steady clock) takes whatever is queued, so the node wakes ``rate`` times a second however
fast the graph runs. Walls, heuristic and policy are sent again every ``full_period`` s (a visualiser that
joins late, or a bag opened in the middle, shows them within that time). Stamps are the newest sensor stamp
seen (simulated time, the stamps of ``/tf``). Cells whose arrow disappears get a DELETE.
"""

from __future__ import annotations

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from haql_core.params import Param
from haql_ros.intake import take_queued
from haql_ros.node_main import main_wrapper
from haql_ros.params import ConfigNode, declare_config
from haql_ros.qos import LATCHED, RELIABLE
from haql_sim.robot import BODY_LENGTH, BODY_WIDTH
from nav_msgs.msg import OccupancyGrid
from rclpy.clock import Clock, ClockType
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from haql_msgs.msg import EpisodeSummary, GreedyPolicy, Heuristic, LearningStep, SonarArray

from ..core.scene import cell_arrows, footprint, sonar_cone, wall_cells

__all__ = ["SceneNode", "main", "scene_parameters"]


def scene_parameters() -> dict:
    """The scene node's parameters."""
    return {
        "rate": Param(4.0, "Hz at which queued data is taken and the changed markers are published", 0.1, 100.0),
        "full_period": Param(2.0, "s between re-sends of walls, heuristic and policy (late joiners)", 0.1, 3600.0),
        "arrow_length": Param(0.7, "arrow length in cells", 0.05, 1.0),
        "robot_length": Param(BODY_LENGTH, "m, body outline along x (haql_sim.robot.BODY_LENGTH)", 0.01, 10.0),
        "robot_width": Param(BODY_WIDTH, "m, body outline along y (haql_sim.robot.BODY_WIDTH)", 0.01, 10.0),
        "path_points": Param(5000, "most points kept of the current episode's path", 2, 10**7),
    }


TOPICS = ("walls", "robot", "sonar", "heuristic", "policy", "path")
_LAST_ONLY = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
_STEPS = QoSProfile(depth=10000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)


def _colour(r, g, b, a=1.0) -> ColorRGBA:
    return ColorRGBA(r=float(r), g=float(g), b=float(b), a=float(a))


def _points(xy: np.ndarray, z: float = 0.0) -> list:
    return [Point(x=x, y=y, z=z) for x, y in np.asarray(xy, dtype=np.float64).reshape(-1, 2).tolist()]


def _marker(
    ns: str,
    mid: int,
    mtype: int,
    frame: str,
    stamp: Time,
    colour: ColorRGBA,
    scale=(1.0, 1.0, 1.0),
    locked: bool = False,
) -> Marker:
    m = Marker()
    m.header.frame_id, m.header.stamp = frame, stamp
    m.ns, m.id, m.type, m.action = ns, int(mid), mtype, Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale.x, m.scale.y, m.scale.z = (float(v) for v in scale)
    m.color = colour
    m.frame_locked = locked
    return m


class SceneNode(ConfigNode):
    """The scene node (see the module docstring)."""

    def __init__(self):
        """Parameters, the inner intake node, publishers and the timer."""
        super().__init__("scene")
        self.p = declare_config(self, scene_parameters(), readme="src/haql_learner/README.md")
        self.intake = rclpy.create_node(
            f"{self.get_name()}_intake", context=self.context, start_parameter_services=False
        )
        sub = self.intake.create_subscription
        self.subs = {
            "map": sub(OccupancyGrid, "map", lambda m: None, LATCHED),
            "sonar": sub(SonarArray, "sonar", lambda m: None, _LAST_ONLY),
            "heuristic": sub(Heuristic, "heuristic", lambda m: None, LATCHED),
            "policy": sub(GreedyPolicy, "greedy_policy", lambda m: None, _LAST_ONLY),
            "step": sub(LearningStep, "learning_step", lambda m: None, _STEPS),
            "episode": sub(EpisodeSummary, "episode_summary", lambda m: None, RELIABLE),
        }
        self.pubs = {t: self.create_publisher(MarkerArray, f"scene/{t}", RELIABLE) for t in TOPICS}
        self.stamp = Time()
        self.walls: Marker | None = None
        self.arrows: dict[str, list[Marker]] = {"heuristic": [], "policy": []}
        self.shown: dict[str, set[int]] = {"heuristic": set(), "policy": set()}
        self.path_key = None
        self.path: list[tuple[float, float]] = []
        self.goal = None
        self._since_full = 0.0
        self._robot_sent = False
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0 / float(self.p["rate"]), self._tick, clock=steady)

    # ------------------------------------------------------------------------------------------- intake
    def _take(self, name: str) -> list:
        return [m for m, _ in take_queued(self.subs[name])]

    def _tick(self) -> None:
        full = False
        self._since_full += 1.0 / float(self.p["rate"])
        if self._since_full >= float(self.p["full_period"]):
            self._since_full, full = 0.0, True
        maps = self._take("map")
        if maps:
            self._set_walls(maps[-1])
        if self.walls is not None and (maps or full):
            self.pubs["walls"].publish(MarkerArray(markers=[self.walls]))
        sonar = self._take("sonar")
        if sonar:
            self.stamp = sonar[-1].header.stamp
            self.pubs["sonar"].publish(MarkerArray(markers=[self._sonar_marker(sonar[-1])]))
        if sonar and (full or not self._robot_sent):
            self._robot_sent = True
            self.pubs["robot"].publish(MarkerArray(markers=self._robot_markers()))
        for name, topic, direction in (
            ("heuristic", "heuristic", self._heuristic_field),
            ("policy", "policy", self._policy_field),
        ):
            got = self._take(name)
            if got:
                self.arrows[topic] = self._arrow_markers(topic, *direction(got[-1]))
            if got or (full and self.arrows[topic]):
                self._publish_arrows(topic)
        steps, episodes = self._take("step"), self._take("episode")
        for e in episodes:
            if any(e.goal_region):
                self.goal = tuple(float(v) for v in e.goal_region)
        if steps or episodes:
            for s in steps:
                key = (s.algorithm, s.session, s.episode)
                if key != self.path_key:
                    self.path_key, self.path = key, []
                self.path.append((s.estimate.x, s.estimate.y))
            del self.path[: -int(self.p["path_points"])]
            self.stamp = steps[-1].header.stamp if steps else self.stamp
            self.pubs["path"].publish(MarkerArray(markers=self._path_markers()))

    # ----------------------------------------------------------------------------------------- markers
    def _set_walls(self, msg: OccupancyGrid) -> None:
        res = float(msg.info.resolution)
        grid = np.asarray(msg.data, dtype=np.int16).reshape(int(msg.info.height), int(msg.info.width))
        centres = wall_cells(grid >= 65, res, (msg.info.origin.position.x, msg.info.origin.position.y))
        m = _marker("walls", 0, Marker.CUBE_LIST, "map", msg.header.stamp, _colour(0.25, 0.25, 0.3), (res, res, 0.3))
        m.points = _points(centres, 0.15)
        self.walls = m

    def _sonar_marker(self, msg: SonarArray) -> Marker:
        m = _marker(
            "sonar",
            0,
            Marker.TRIANGLE_LIST,
            msg.header.frame_id or "base_link",
            msg.header.stamp,
            _colour(0.1, 0.6, 1.0, 0.35),
        )
        mx = msg.mount_x if len(msg.mount_x) else [0.0] * len(msg.ranges)
        my = msg.mount_y if len(msg.mount_y) else [0.0] * len(msg.ranges)
        tri = [sonar_cone(x, y, a, r, float(msg.cone_width)) for x, y, a, r in zip(mx, my, msg.beam_angles, msg.ranges)]
        m.points = _points(np.concatenate(tri) if tri else np.zeros((0, 2)), 0.05)
        return m

    def _robot_markers(self) -> list:
        outline = footprint(float(self.p["robot_length"]), float(self.p["robot_width"]))
        est = _marker(
            "robot", 0, Marker.LINE_STRIP, "base_link", Time(), _colour(1.0, 0.55, 0.0), (0.03, 0, 0), locked=True
        )
        truth = _marker(
            "robot_truth",
            0,
            Marker.LINE_STRIP,
            "base_link_truth",
            Time(),
            _colour(0.5, 0.5, 0.5, 0.8),
            (0.02, 0, 0),
            locked=True,
        )
        est.points = _points(outline, 0.25)
        truth.points = _points(outline, 0.25)
        return [est, truth]

    @staticmethod
    def _heuristic_field(msg: Heuristic):
        d = np.asarray(msg.direction, dtype=np.float64).reshape(int(msg.rows), int(msg.cols))
        return d, float(msg.cell_size), (float(msg.origin_x), float(msg.origin_y)), msg.header.stamp

    @staticmethod
    def _policy_field(msg: GreedyPolicy):
        d = np.asarray(msg.direction, dtype=np.float64).reshape(int(msg.rows), int(msg.cols))
        return d, float(msg.cell_size), (float(msg.origin_x), float(msg.origin_y)), msg.header.stamp

    def _arrow_markers(self, ns: str, direction, cell_size, origin, stamp) -> list:
        arrows = cell_arrows(direction, cell_size, origin, float(self.p["arrow_length"]))
        colour = _colour(0.9, 0.2, 0.2, 0.9) if ns == "heuristic" else _colour(0.2, 0.75, 0.3, 0.9)
        z = 0.02 if ns == "heuristic" else 0.04
        out = []
        for cell, a, b in zip(arrows.cells.tolist(), arrows.start.tolist(), arrows.end.tolist()):
            m = _marker(
                ns,
                cell,
                Marker.ARROW,
                "map",
                stamp,
                colour,
                (0.04 * cell_size / 0.5, 0.1 * cell_size / 0.5, 0.12 * cell_size / 0.5),
            )
            m.points = [Point(x=a[0], y=a[1], z=z), Point(x=b[0], y=b[1], z=z)]
            out.append(m)
        return out

    def _publish_arrows(self, ns: str) -> None:
        markers = list(self.arrows[ns])
        ids = {m.id for m in markers}
        for gone in sorted(self.shown[ns] - ids):
            d = Marker()
            d.header.frame_id, d.ns, d.id, d.action = "map", ns, gone, Marker.DELETE
            markers.append(d)
        self.shown[ns] = ids
        self.pubs[ns].publish(MarkerArray(markers=markers))

    def _path_markers(self) -> list:
        m = _marker("path", 0, Marker.LINE_STRIP, "map", self.stamp, _colour(1.0, 0.85, 0.1), (0.03, 0, 0))
        m.points = _points(np.asarray(self.path, dtype=np.float64) if self.path else np.zeros((0, 2)), 0.06)
        out = [m]
        if self.goal is not None:
            x0, x1, y0, y1 = self.goal
            g = _marker(
                "goal", 0, Marker.CUBE, "map", self.stamp, _colour(0.1, 0.9, 0.2, 0.35), (x1 - x0, y1 - y0, 0.02)
            )
            g.pose.position.x, g.pose.position.y = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
            out.append(g)
        return out

    def on_shutdown(self) -> None:
        """Destroy the inner intake node (called by haql_ros.node_main.run_node)."""
        self.intake.destroy_node()


main = main_wrapper(SceneNode, name="scene")


if __name__ == "__main__":
    main()
