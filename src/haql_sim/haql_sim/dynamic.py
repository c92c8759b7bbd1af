"""The ``dynamic`` backend: the macro-actions as wheel-motor commands under pybullet physics.

Each macro-action is a rest-to-rest trapezoidal velocity profile (``linear_speed``/``linear_accel`` or
``angular_speed``/``angular_accel``) commanded to the two wheel velocity motors (torque limit
``wheel_max_torque``) at ``physics_rate`` Hz. The action ends when the wheel encoders report the commanded
distance or angle (closed loop on the encoders, like a real P2DX), so slip shows up as a difference between
the commanded and the true motion; the first contact with a wall stops the motors and sets ``bumped``, and
so does, with ``translation_stop = turnable``, a wall within the turning circle plus the braking distance.
"""

from __future__ import annotations

import math

import pybullet as pb
from haql_core.robot import MacroAction

from . import kernels, robot
from .world import World

__all__ = ["DynamicDrive"]

_MAX_ACTION_TIME = 10.0  # s of simulated time before an action is abandoned
_SETTLE_TIME = 0.3  # s of braking after the profile
_REST_SPEED = 5e-3  # m/s: the robot counts as stopped
_SOLVER_ITERATIONS = 10


class DynamicDrive:
    """Wheel-motor control of the World's robot (see the module docstring)."""

    def __init__(self, world: World, config):
        self.w = world
        self.cfg = config
        self.dt = 1.0 / config.physics_rate
        cid = world.client
        pb.setTimeStep(self.dt, physicsClientId=cid)
        # 10 solver iterations (pybullet default 50): 2-3x faster steps; free-space motion is unchanged within
        # a few millimetres (tests/sim: backends agree), contacts stay stable for this light, slow robot
        pb.setPhysicsEngineParameter(numSolverIterations=_SOLVER_ITERATIONS, physicsClientId=cid)
        names = {
            pb.getJointInfo(world.robot_id, j, physicsClientId=cid)[1].decode(): j
            for j in range(pb.getNumJoints(world.robot_id, physicsClientId=cid))
        }
        try:
            self.left, self.right = names["left_wheel_joint"], names["right_wheel_joint"]
        except KeyError:
            raise RuntimeError("URDF has no left_wheel_joint/right_wheel_joint") from None
        caster = names.get("caster_joint", None)
        for j in (self.left, self.right):
            pb.changeDynamics(world.robot_id, j, lateralFriction=config.wheel_friction, physicsClientId=cid)
        if caster is not None:  # a swivel caster: no lateral resistance
            pb.changeDynamics(
                world.robot_id,
                caster,
                lateralFriction=0.0,
                spinningFriction=0.0,
                rollingFriction=0.0,
                physicsClientId=cid,
            )
        pb.changeDynamics(world.floor_id, -1, lateralFriction=1.0, physicsClientId=cid)

    # ----------------------------------------------------------------------------------------------
    def reset(self, x: float, y: float, theta: float) -> tuple[float, float, float]:
        """Place the robot at rest on the floor at a pose; return the settled pose."""
        cid, rid = self.w.client, self.w.robot_id
        self.w.place(x, y, theta, z=0.001)
        pb.resetBaseVelocity(rid, [0, 0, 0], [0, 0, 0], physicsClientId=cid)
        for j in (self.left, self.right):
            pb.resetJointState(rid, j, 0.0, 0.0, physicsClientId=cid)
        self._command(0.0, 0.0)
        for _ in range(int(0.1 / self.dt)):
            pb.stepSimulation(physicsClientId=cid)
        return self.w.base_pose()

    def execute(self, act: MacroAction) -> tuple[tuple[float, float, float], bool, float, tuple[float, float, float]]:
        """Run one macro-action; return ``(true_pose, bumped, duration_s, encoder_pose)``.

        ``encoder_pose`` is the start pose advanced by wheel-encoder dead reckoning (differential-drive
        kinematics integrated every physics step), so it includes the effect of wheel slip.
        """
        cfg = self.cfg
        if act.translation != 0:
            sign = float(act.translation)
            target, vmax, amax, linear = cfg.step_distance, cfg.linear_speed, cfg.linear_accel, True
        else:
            sign = float(act.rotation)
            target, vmax, amax, linear = cfg.turn_angle, cfg.angular_speed, cfg.angular_accel, False
        cid, rid = self.w.client, self.w.robot_id
        l0, r0 = self._wheels()
        self._enc = list(self.w.base_pose())
        self._enc_prev = (l0, r0)
        v, steps, bumped = 0.0, 0, False
        x0, y0, _ = self._enc
        radius = self.w.stop_radius(cfg.translation_stop, x0, y0) if linear else 0.0
        max_steps = int(_MAX_ACTION_TIME / self.dt)
        while steps < max_steps:
            left, right = self._enc_prev
            dl, dr = (left - l0) * robot.WHEEL_RADIUS, (right - r0) * robot.WHEEL_RADIUS
            progress = sign * ((dl + dr) / 2 if linear else (dr - dl) / robot.WHEEL_SEPARATION)
            remaining = target - progress
            if remaining <= 1e-4:
                break
            v = min(vmax, v + amax * self.dt, math.sqrt(2.0 * amax * remaining))
            lin, ang = (sign * v, 0.0) if linear else (0.0, sign * v)
            self._command(lin, ang)
            pb.stepSimulation(physicsClientId=cid)
            self._integrate_encoders()
            steps += 1
            if self._blocked(lin, ang) or (radius > 0.0 and self._within(radius + v * v / (2.0 * amax))):
                bumped = True
                break
        self._command(0.0, 0.0)
        for _ in range(int(_SETTLE_TIME / self.dt)):
            pb.stepSimulation(physicsClientId=cid)
            self._integrate_encoders()
            steps += 1
            lin, ang = pb.getBaseVelocity(rid, physicsClientId=cid)
            if math.hypot(lin[0], lin[1]) < _REST_SPEED and abs(ang[2]) < _REST_SPEED:
                break
        return self.w.base_pose(), bumped, steps * self.dt, (self._enc[0], self._enc[1], self._enc[2])

    def _within(self, radius: float) -> bool:
        """True if a wall is within ``radius`` of the true axle midpoint (the turnable stop, braking included)."""
        x, y, _ = self.w.base_pose()
        return bool(kernels.disc_hits_boxes(x, y, radius, self.w.boxes))

    def _integrate_encoders(self) -> None:
        """Advance the encoder dead-reckoning pose by the wheel rotation of the last physics step."""
        left, right = self._wheels()
        dl = (left - self._enc_prev[0]) * robot.WHEEL_RADIUS
        dr = (right - self._enc_prev[1]) * robot.WHEEL_RADIUS
        self._enc_prev = (left, right)
        ds, dth = 0.5 * (dl + dr), (dr - dl) / robot.WHEEL_SEPARATION
        h = self._enc[2] + 0.5 * dth
        self._enc[0] += ds * math.cos(h)
        self._enc[1] += ds * math.sin(h)
        self._enc[2] += dth

    # ----------------------------------------------------------------------------------------------
    def _wheels(self) -> tuple[float, float]:
        cid, rid = self.w.client, self.w.robot_id
        return (
            pb.getJointState(rid, self.left, physicsClientId=cid)[0],
            pb.getJointState(rid, self.right, physicsClientId=cid)[0],
        )

    def _command(self, v: float, omega: float) -> None:
        """Wheel velocity targets for body velocity ``v`` (m/s) and yaw rate ``omega`` (rad/s)."""
        half = robot.WHEEL_SEPARATION / 2
        wl, wr = (v - omega * half) / robot.WHEEL_RADIUS, (v + omega * half) / robot.WHEEL_RADIUS
        pb.setJointMotorControlArray(
            self.w.robot_id,
            [self.left, self.right],
            pb.VELOCITY_CONTROL,
            targetVelocities=[wl, wr],
            forces=[self.cfg.wheel_max_torque] * 2,
            physicsClientId=self.w.client,
        )

    def _blocked(self, v: float, omega: float) -> bool:
        """True if a wall contact opposes the commanded motion (body velocity ``v``, yaw rate ``omega``).

        A contact blocks when the commanded velocity of the contact point points into the wall, so a robot
        pressed against a wall can still back or turn away from it.
        """
        cid, rid = self.w.client, self.w.robot_id
        x, y, th = self.w.base_pose()
        if self.w.clearance_at(x, y) > robot.CIRCUMSCRIBED_RADIUS + 0.02:
            return False  # no wall within reach of the body
        vx, vy = v * math.cos(th), v * math.sin(th)
        for wall in self.w.wall_ids:
            for c in pb.getContactPoints(rid, wall, physicsClientId=cid):
                px, py = c[5][0] - x, c[5][1] - y  # contact point on the robot, relative to the axle midpoint
                n = c[7]  # contact normal on the wall, pointing towards the robot
                if (vx - omega * py) * n[0] + (vy + omega * px) * n[1] < -1e-6:
                    return True
        return False
