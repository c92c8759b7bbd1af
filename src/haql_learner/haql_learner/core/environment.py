"""Robot environments the learning session runs against (one protocol, several back ends).

* :class:`IdealizedRobot` -- perfect localization in a box with rectangular walls and the paper's
  macro-actions (ahead/back 0.5 m, turns of 0.35 rad); the fast model used by tests and for the
  measurements of issue 7.
* :class:`SimulatedRobot` (in :mod:`haql_learner.core.simulated`) -- the pybullet simulator core of ``haql_sim``
  plus Monte Carlo localization of ``haql_localization``, called in the lockstep order of the node graph.

Both return an :class:`Observation` per reset/action: the pose estimate the learner acts on, the true
pose (analysis only), whether the action bumped, and the sensor stamp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from haql_core.robot import MacroAction, wrap_angle


__all__ = ["IdealizedRobot", "Observation", "RobotEnvironment"]


@dataclass(frozen=True)
class Observation:
    """What the learner gets after a reset or an action.

    Attributes:
        estimate: (x, y, theta) localization estimate, metres/radians, map frame.
        truth: (x, y, theta) true pose (never used for learning).
        bumped: the action was stopped by an obstacle.
        stamp_ns: simulated time of the sensor data, nanoseconds.
    """

    estimate: tuple[float, float, float]
    truth: tuple[float, float, float]
    bumped: bool = False
    stamp_ns: int = 0


class RobotEnvironment(Protocol):
    """Episode interface used by :func:`haql_learner.core.session.run_session`."""

    def reset(self) -> Observation:
        """Place the robot at a random pose, re-initialise localization, return the first observation."""

    def step(self, action: int) -> Observation:
        """Execute one macro-action and return the observation after it."""


class IdealizedRobot:
    """A disc robot in a rectangular room with perfect localization (the model of issue 7).

    Args:
        rng: generator for the random start poses.
        size: (width, height) of the room, metres (10 x 10 by default, Sec. 6.3).
        walls: interior wall rectangles ``(x_min, y_min, x_max, y_max)`` in metres.
        radius: robot radius for collisions (m).
        step_length: distance of AHEAD/BACK (0.5 m, "a distance corresponding to the robot diameter").
        turn_angle: rotation of TURN_LEFT/TURN_RIGHT (0.35 rad).
        action_seconds: simulated duration of one action (for stamps only).
    """

    def __init__(
        self,
        rng: np.random.Generator,
        size=(10.0, 10.0),
        walls=(),
        radius: float = 0.2,
        step_length: float = 0.5,
        turn_angle: float = 0.35,
        action_seconds: float = 2.0,
    ):
        """Room geometry and action parameters; the robot is placed by :meth:`reset`."""
        self.rng = rng
        self.size = (float(size[0]), float(size[1]))
        self.walls = [tuple(float(v) for v in w) for w in walls]
        self.radius = float(radius)
        self.step_length = float(step_length)
        self.turn_angle = float(turn_angle)
        self._dt_ns = int(action_seconds * 1e9)
        self.pose = (0.0, 0.0, 0.0)
        self.stamp_ns = 0

    def collides(self, x: float, y: float) -> bool:
        """True when the disc at (x, y) overlaps a wall or leaves the room."""
        r = self.radius
        if x < r or y < r or x > self.size[0] - r or y > self.size[1] - r:
            return True
        for x0, y0, x1, y1 in self.walls:
            cx = min(max(x, x0), x1)
            cy = min(max(y, y0), y1)
            if (x - cx) ** 2 + (y - cy) ** 2 < r * r:
                return True
        return False

    def _obs(self, bumped: bool) -> Observation:
        self.stamp_ns += self._dt_ns
        return Observation(estimate=self.pose, truth=self.pose, bumped=bumped, stamp_ns=self.stamp_ns)

    def reset(self) -> Observation:
        """Uniformly random collision-free pose."""
        while True:
            x = self.rng.uniform(0.0, self.size[0])
            y = self.rng.uniform(0.0, self.size[1])
            if not self.collides(x, y):
                break
        th = self.rng.uniform(-math.pi, math.pi)
        self.pose = (x, y, th)
        return self._obs(False)

    def get_state(self) -> dict:
        """State to continue from at an episode boundary (a checkpoint): the start-pose stream, pose and clock."""
        return {"rng": self.rng.bit_generator.state, "pose": list(self.pose), "stamp_ns": self.stamp_ns}

    def set_state(self, state: dict) -> None:
        """Restore :meth:`get_state` (the next call must be :meth:`reset`)."""
        self.rng.bit_generator.state = state["rng"]
        self.pose = tuple(float(v) for v in state["pose"])
        self.stamp_ns = int(state["stamp_ns"])

    def set_pose(self, x: float, y: float, theta: float) -> Observation:
        """Place the robot at a given pose (e.g. the Fig 24 start in the bottom-left cell)."""
        if self.collides(x, y):
            raise ValueError(f"pose ({x}, {y}) is in collision")
        self.pose = (float(x), float(y), float(theta))
        return self._obs(False)

    def step(self, action: int) -> Observation:
        """Execute a macro-action; translations stop at contact (bumped)."""
        x, y, th = self.pose
        a = MacroAction(int(action))
        if a.rotation != 0:
            th = wrap_angle(th + a.rotation * self.turn_angle)
            self.pose = (x, y, th)
            return self._obs(False)
        sign = float(a.translation)
        n = 20
        ds = sign * self.step_length / n
        bumped = False
        for _ in range(n):
            nx, ny = x + ds * math.cos(th), y + ds * math.sin(th)
            if self.collides(nx, ny):
                bumped = True
                break
            x, y = nx, ny
        self.pose = (x, y, th)
        return self._obs(bumped)
