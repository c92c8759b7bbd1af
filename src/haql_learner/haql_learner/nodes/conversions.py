"""Conversions between haql_msgs / standard messages and the learner core's records (no logic here)."""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Pose2D
from haql_ros.conversions import stamp_from_ns, stamp_to_ns, yaw_from_quaternion
from nav_msgs.msg import OccupancyGrid

from haql_msgs.msg import EpisodeSummary, GreedyPolicy, Heuristic, LearningStep

from ..core.heuristic import RobotHeuristic
from ..core.session import EpisodeRecord, StepRecord
from ..core.state import StateSpace

__all__ = [
    "episode_msg",
    "greedy_policy_msg",
    "grid_msg",
    "heuristic_from_msg",
    "heuristic_msg",
    "pose_from_msg",
    "stamp_from_ns",
    "stamp_to_ns",
    "step_msg",
]


def pose_from_msg(msg) -> tuple[float, float, float]:
    """(x, y, theta) of a PoseWithCovarianceStamped, Odometry or PoseStamped message."""
    p = msg.pose
    while hasattr(p, "pose"):
        p = p.pose
    return float(p.position.x), float(p.position.y), yaw_from_quaternion(p.orientation)


def _pose2d(p) -> Pose2D:
    return Pose2D(x=float(p[0]), y=float(p[1]), theta=float(p[2]))


def step_msg(r: StepRecord) -> LearningStep:
    """haql_msgs/LearningStep of one step record."""
    m = LearningStep()
    m.header.stamp = stamp_from_ns(r.stamp_ns)
    m.header.frame_id = "map"
    m.algorithm, m.session, m.episode, m.step = r.algorithm, r.session, r.episode, r.step
    m.state, m.action, m.next_state, m.reward = r.state, r.action, r.next_state, float(r.reward)
    m.heuristic_active, m.heuristic_action = r.heuristic_active, r.heuristic_action
    m.exploratory, m.bumped = r.exploratory, r.bumped
    m.estimate, m.ground_truth = _pose2d(r.estimate), _pose2d(r.ground_truth)
    return m


def episode_msg(r: EpisodeRecord, stamp_ns: int, goal=None) -> EpisodeSummary:
    """haql_msgs/EpisodeSummary of one episode record (``goal``: the GoalRegion of the goal test, if known)."""
    m = EpisodeSummary()
    m.header.stamp = stamp_from_ns(stamp_ns)
    m.header.frame_id = "map"
    m.algorithm, m.session, m.episode, m.steps = r.algorithm, r.session, r.episode, r.steps
    m.total_reward, m.reached_goal, m.truncated = float(r.total_reward), r.reached_goal, r.truncated
    m.heuristic_active, m.ground_truth_in_goal = r.heuristic_active, r.ground_truth_in_goal
    m.wall_seconds = float(r.wall_seconds)
    m.start_ground_truth = _pose2d(r.start_truth)
    if goal is not None:
        m.goal_region = [float(goal.x_min), float(goal.x_max), float(goal.y_min), float(goal.y_max)]
    return m


def heuristic_msg(h: RobotHeuristic, eta: float, stamp_ns: int) -> Heuristic:
    """haql_msgs/Heuristic of a robot heuristic."""
    c = h.space.config
    m = Heuristic()
    m.header.stamp = stamp_from_ns(stamp_ns)
    m.header.frame_id = "map"
    m.rows, m.cols = c.cells_y, c.cells_x
    m.cell_size, m.origin_x, m.origin_y = float(c.cell_size), float(c.origin_x), float(c.origin_y)
    m.direction = h.direction.astype(np.float64).reshape(-1).tolist()
    m.iteration = h.iteration.astype(np.int32).reshape(-1).tolist()
    m.sketch = h.sketch.astype(np.uint8).reshape(-1).tobytes()
    m.eta = float(eta)
    m.goal_cells = [int(g) for g in h.goal_cells]
    return m


def heuristic_from_msg(m: Heuristic, space: StateSpace) -> RobotHeuristic:
    """Robot heuristic (policy recomputed by the same rule) from a haql_msgs/Heuristic."""
    rows, cols = int(m.rows), int(m.cols)
    c = space.config
    if (rows, cols) != (c.cells_y, c.cells_x):
        raise ValueError(f"heuristic grid {rows}x{cols} does not match the state space {c.cells_y}x{c.cells_x}")
    sketch = (
        np.frombuffer(bytes(m.sketch), dtype=np.uint8)
        if isinstance(m.sketch, (bytes, bytearray))
        else np.asarray(m.sketch, dtype=np.uint8)
    )
    return RobotHeuristic(
        space=space,
        direction=np.asarray(m.direction, dtype=np.float64).reshape(rows, cols),
        iteration=np.asarray(m.iteration, dtype=np.int64).reshape(rows, cols),
        sketch=sketch.reshape(rows, cols) > 0,
        goal_cells=[int(g) for g in m.goal_cells],
    )


def grid_msg(values: np.ndarray, space: StateSpace, stamp_ns: int) -> OccupancyGrid:
    """nav_msgs/OccupancyGrid of a per-cell array scaled to 0..100 (visits or the 0/1 sketch)."""
    c = space.config
    g = OccupancyGrid()
    g.header.stamp = stamp_from_ns(stamp_ns)
    g.header.frame_id = "map"
    g.info.resolution = float(c.cell_size)
    g.info.width, g.info.height = c.cells_x, c.cells_y
    g.info.origin.position.x, g.info.origin.position.y = float(c.origin_x), float(c.origin_y)
    g.info.origin.orientation.w = 1.0
    v = np.asarray(values, dtype=np.float64)
    top = v.max() if v.size and v.max() > 0 else 1.0
    g.data = np.round(100.0 * v / top).astype(np.int8).reshape(-1).tolist()
    return g


def greedy_policy_msg(
    actions: np.ndarray,
    direction: np.ndarray,
    space: StateSpace,
    algorithm: str,
    session: int,
    episode: int,
    step: int,
    stamp_ns: int,
) -> GreedyPolicy:
    """haql_msgs/GreedyPolicy of per-state greedy actions and per-cell directions (:mod:`..core.scene`)."""
    c = space.config
    m = GreedyPolicy()
    m.header.stamp = stamp_from_ns(stamp_ns)
    m.header.frame_id = "map"
    m.algorithm, m.session, m.episode, m.step = algorithm, int(session), int(episode), int(step)
    m.rows, m.cols = c.cells_y, c.cells_x
    m.cell_size, m.origin_x, m.origin_y = float(c.cell_size), float(c.origin_x), float(c.origin_y)
    m.heading_sectors, m.sector_offset = c.heading_sectors, float(space.sector_offset)
    m.greedy_action = np.asarray(actions, dtype=np.uint8).tobytes()
    m.direction = np.asarray(direction, dtype=np.float64).reshape(-1).tolist()
    return m
