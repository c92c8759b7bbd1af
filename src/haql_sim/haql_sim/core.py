"""ROS-free simulator core: a Pioneer 2DX in a map_server arena, the paper's four macro-actions.

Bianchi et al. (2008), Sec. 6.3: "Four actions were defined as executable by the robot: move ahead or
backwards (a distance corresponding to the robot diameter) and turn 0.35 radians either clockwise or
anticlockwise", in a 10 m x 10 m room, with sonar and encoder error models (the paper used Saphira 8.0).

Usage::

    sim = Simulator(SimConfig(seed=1))
    r = sim.reset()                      # random collision-free pose
    r = sim.execute(MacroAction.AHEAD)   # r.bumped, r.true_pose, r.odom_pose, r.ranges, r.time

Two backends share this interface (``SimConfig.backend``): ``kinematic`` moves the body along the
commanded path in small sub-steps with exact contact tests and stops it at the first contact (bisection to
``contact_tolerance``); ``dynamic`` drives the wheel motors under pybullet physics at ``physics_rate`` Hz
with torque limits, acceleration ramps and wheel slip, and stops at the first contact that opposes the
motion. Contact tests and sonar rays run either as numba kernels on the wall boxes of the pybullet world
(``query_engine="boxes"``, default, ~5x faster) or as pybullet queries (``"pybullet"``); both give the same
trajectories (tests/sim).

Implementation notes (departures from / additions to the paper):

* Simulated time advances with the actions: each action lasts the time of a trapezoidal velocity profile
  over the distance actually travelled (kinematic) or the physics steps (dynamic), plus ``sensing_time``.
* The kinematic backend adds small Gaussian actuation errors (``actuation_distance_std``,
  ``actuation_heading_std``) to the true motion; the dynamic backend's errors come from the physics.
* Odometry is the measured motion corrupted with the odometry motion model (see :mod:`haql_sim.odometry`);
  the measured motion is the true motion (kinematic) or the wheel-encoder dead reckoning (dynamic: slip
  makes it differ from the true motion).
* Sonar: each of the 8 cones is ``rays_per_cone`` rays, the shortest hit wins; Gaussian noise, clipping
  to ``[sonar_min_range, sonar_max_range]`` and no-echo (max-range) readings. No specular reflections.
* A robot pressed against a wall stays put for actions that push into it (``bumped``, no motion: "allowing
  it to get immobilized", Sec. 6.3) but can back or turn away when that motion is free.
* Four independent random streams (reset, actuation, odometry, sonar) are spawned from ``seed``
  (``numpy.random.SeedSequence``), so that, e.g., extra ``sense()`` calls do not change the trajectory.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from haql_core.occupancy_map import MapFormatError, OccupancyMap, load_map
from haql_core.params import config_field, describe
from haql_core.robot import MacroAction, Pose2D, wrap_angle

from . import kernels, robot
from .world import World, WorldError

__all__ = ["ActionResult", "SimConfig", "SimError", "Simulator", "config_from_dict"]


class SimError(RuntimeError):
    """A bad map, URDF, configuration, action code or reset pose; the message is one line."""


_f = functools.partial(config_field, read_only=False)  # simulator fields may change at run time unless marked


@dataclass(frozen=True)
class SimConfig:
    """Simulator configuration; defaults are the paper's values where it gives them (Sec. 6.3).

    Each field is a :func:`haql_core.params.config_field` (description, range, read-only; ``SimConfig.describe()``);
    the ROS parameters of the simulator node have the same names.
    """

    map_yaml: str = _f("", "map_server yaml of the arena; empty = the shipped default arena", read_only=True)
    urdf: str = _f("", "robot URDF; empty = the shipped Pioneer 2DX (haql_sim/urdf/pioneer2dx.urdf)", read_only=True)
    backend: str = _f(
        "kinematic",
        "'kinematic' (fast sub-step sweep) or 'dynamic' (wheel motors under physics)",
        read_only=True,
        choices=("kinematic", "dynamic"),
    )
    seed: int = _f(
        0, "root seed of every random stream (reset, actuation, odometry, sonar)", 0, 2**31 - 1, read_only=True
    )
    step_distance: float = _f(0.5, "AHEAD/BACK distance (m): one robot diameter = the 0.5 m cell (Sec. 6.3)", 0.01, 2.0)
    turn_angle: float = _f(0.35, "TURN_LEFT/TURN_RIGHT angle (rad), 0.35 rad (Sec. 6.3)", 0.01, math.pi)
    linear_speed: float = _f(0.4, "cruise speed of AHEAD/BACK (m/s)", 0.05, 2.0)
    linear_accel: float = _f(0.5, "acceleration/deceleration ramp of AHEAD/BACK (m/s^2)", 0.05, 5.0)
    angular_speed: float = _f(1.0, "cruise rate of the turns (rad/s)", 0.05, 5.0)
    angular_accel: float = _f(2.0, "angular acceleration ramp of the turns (rad/s^2)", 0.05, 20.0)
    sensing_time: float = _f(
        0.1, "time added to each action for firing the sonar ring (s); keeps stamps distinct", 0.001, 5.0
    )
    actuation_distance_std: float = _f(
        0.01, "kinematic: std of the travelled-distance error of AHEAD/BACK (m)", 0.0, 0.5
    )
    actuation_heading_std: float = _f(0.01, "kinematic: std of the heading error of every action (rad)", 0.0, 0.5)
    substep_distance: float = _f(0.05, "kinematic: collision-check spacing along AHEAD/BACK (m)", 0.005, 0.1)
    substep_angle: float = _f(0.1, "kinematic: collision-check spacing along turns (rad)", 0.01, 0.3)
    contact_tolerance: float = _f(
        0.001, "kinematic: distance to the wall at which a bumped motion stops (m)", 1e-4, 0.02
    )
    sonar_noise_std: float = _f(0.03, "std of the Gaussian sonar range noise (m)", 0.0, 1.0)
    sonar_dropout_prob: float = _f(0.02, "probability of a no-echo (max-range) sonar reading", 0.0, 1.0)
    sonar_max_range: float = _f(5.0, "sonar maximum range (m); also the no-echo reading", 0.5, 20.0)
    sonar_min_range: float = _f(0.1, "sonar minimum range (m); closer echoes read as this", 0.0, 1.0)
    sonar_cone_width: float = _f(math.radians(15.0), "full opening angle of each sonar cone (rad)", 0.0, 1.0)
    query_engine: str = _f(
        "boxes",
        "geometric queries (sonar rays; kinematic contacts): 'boxes' (numba kernels on "
        "the wall boxes of the pybullet world) or 'pybullet' (rayTestBatch, getClosestPoints); "
        "same results",
        read_only=True,
        choices=("boxes", "pybullet"),
    )
    rays_per_cone: int = _f(3, "rays cast per sonar cone, spread over the cone; the shortest hit wins", 1, 32)
    odom_alpha1: float = _f(
        0.005, "rotation noise from rotation, alpha1 (Thrun et al. 2005, Table 5.6) (rad^2/rad^2)", 0.0, 1.0
    )
    odom_alpha2: float = _f(0.001, "rotation noise from translation, alpha2 (Table 5.6) (rad^2/m^2)", 0.0, 1.0)
    odom_alpha3: float = _f(0.002, "translation noise from translation, alpha3 (Table 5.6) (m^2/m^2)", 0.0, 1.0)
    odom_alpha4: float = _f(0.001, "translation noise from rotation, alpha4 (Table 5.6) (m^2/rad^2)", 0.0, 1.0)
    physics_rate: float = _f(240.0, "dynamic: physics steps per simulated second (Hz)", 60.0, 2000.0, read_only=True)
    wheel_max_torque: float = _f(3.0, "dynamic: torque limit of each wheel motor (N m)", 0.1, 50.0)
    wheel_friction: float = _f(0.9, "dynamic: wheel-floor lateral friction coefficient", 0.05, 2.0, read_only=True)
    reset_clearance: float = _f(0.05, "minimum gap between the robot and any wall at a random reset (m)", 0.0, 2.0)
    translation_stop: str = _f(
        "contact",
        "where AHEAD/BACK stop before an obstacle: 'contact' (at the first touch "
        "of the footprint, where the rectangular body may be unable to turn: 'allowing it to "
        "get immobilized', Sec. 6.3) or 'turnable' (while the robot can still turn in place: "
        "the circle around its footprint stays off the walls); both report bumped",
        choices=("contact", "turnable"),
    )

    @classmethod
    def describe(cls) -> dict[str, dict]:
        """Return ``{field: {"doc", "range", "read_only", "choices", "default", "type"}}`` for every field."""
        return describe(cls)

    def validate(self) -> None:
        """Raise :class:`SimError` naming the first field outside its range or choices."""
        for name, meta in self.describe().items():
            value = getattr(self, name)
            typ = meta["type"]
            if typ is float and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            if not isinstance(value, typ) or isinstance(value, bool):
                raise SimError(f"config {name}: expected {typ.__name__}, got {value!r}")
            if meta["choices"] and value not in meta["choices"]:
                raise SimError(f"config {name}: {value!r} is not one of {', '.join(meta['choices'])}")
            lo, hi = meta["range"]
            if lo is not None and not (lo <= value <= hi):
                raise SimError(f"config {name}: {value} outside [{lo}, {hi}]")
        if self.sonar_min_range >= self.sonar_max_range:
            raise SimError("config sonar_min_range must be smaller than sonar_max_range")


def config_from_dict(values: dict) -> SimConfig:
    """Build a validated :class:`SimConfig` from ``{field: value}`` (e.g. ROS parameters); unknown keys are errors."""
    names = {f.name: f for f in dataclasses.fields(SimConfig)}
    unknown = sorted(set(values) - set(names))
    if unknown:
        raise SimError(f"unknown simulator parameter(s): {', '.join(unknown)}")
    kwargs = {}
    for k, v in values.items():
        if names[k].type in ("float", float) and isinstance(v, int) and not isinstance(v, bool):
            v = float(v)
        kwargs[k] = v
    cfg = SimConfig(**kwargs)
    cfg.validate()
    return cfg


@dataclass(frozen=True)
class ActionResult:
    """Outcome of one macro-action (or of a reset, with ``action == -1``).

    Attributes:
        bumped: the motion was stopped by a wall before completing.
        step: number of actions executed since the last reset.
        time: simulated time (s) at the end of the action; the stamp of every message of this action.
        true_pose: ground-truth pose after the action.
        odom_pose: dead-reckoning pose after the action (drifts from ``true_pose``).
        ranges: float64[8] sonar readings (m) in the order of ``Simulator.sonar_mounts``.
        odom_covariance: float64[3, 3] first-order covariance of ``odom_pose`` (x, y, theta).
        action: the executed action code; -1 for a reset.
        time_ns: ``time`` in integer nanoseconds (exact, for message stamps).
    """

    bumped: bool
    step: int
    time: float
    true_pose: Pose2D
    odom_pose: Pose2D
    ranges: np.ndarray
    odom_covariance: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    action: int = -1
    time_ns: int = 0


def _profile_time(distance: float, speed: float, accel: float) -> float:
    """Duration (s) of a rest-to-rest trapezoidal (or triangular) velocity profile over ``distance``."""
    distance = abs(distance)
    if distance <= 0.0:
        return 0.0
    if distance >= speed * speed / accel:
        return distance / speed + speed / accel
    return 2.0 * math.sqrt(distance / accel)


class Simulator:
    """Pioneer 2DX simulator (see the module docstring).

    Args:
        config: the configuration; validated here.

    Raises:
        SimError: bad configuration, missing/malformed map, URDF that fails to load.
    """

    def __init__(self, config: SimConfig | None = None):
        config = config or SimConfig()
        config.validate()
        self.config = config
        map_path = Path(config.map_yaml) if config.map_yaml else _default_map_path()
        try:
            self.map: OccupancyMap = load_map(map_path)
        except MapFormatError as exc:
            raise SimError(str(exc)) from None
        if not self.map.free.any():
            raise SimError(f"{map_path}: the map has no free cell")
        try:
            self._world = World(self.map, dynamic=config.backend == "dynamic", urdf=config.urdf or None)
        except WorldError as exc:
            raise SimError(str(exc)) from None
        streams = np.random.SeedSequence(config.seed).spawn(4)
        self._rng_reset, self._rng_act, self._rng_odom, self._rng_sonar = (np.random.default_rng(s) for s in streams)
        self.sonar_mounts = robot.SONAR_MOUNTS.copy()
        self.sonar_cone_width = config.sonar_cone_width
        self.sonar_min_range = config.sonar_min_range
        self.sonar_max_range = config.sonar_max_range
        self._alphas = np.array([config.odom_alpha1, config.odom_alpha2, config.odom_alpha3, config.odom_alpha4])
        self._setup_rays()
        if config.backend == "dynamic":
            from .dynamic import DynamicDrive  # only when asked for (dynamic.py does not import this module)

            try:
                self._drive = DynamicDrive(self._world, config)
            except RuntimeError as exc:
                self._world.close()
                raise SimError(f"{config.urdf or 'URDF'}: {exc}") from None
        else:
            self._drive = None
        self._time_ns = 0
        self.step = 0
        self._true = (0.0, 0.0, 0.0)
        self._odom = np.zeros(3)
        self._odom_cov = np.zeros((3, 3))
        self._has_pose = False

    # ------------------------------------------------------------------------------------ properties
    @property
    def true_pose(self) -> Pose2D:
        """Ground-truth pose (map frame)."""
        return Pose2D(float(self._true[0]), float(self._true[1]), float(self._true[2]))

    @property
    def odom_pose(self) -> Pose2D:
        """Dead-reckoning pose (odom frame == map frame at the last reset)."""
        return Pose2D(float(self._odom[0]), float(self._odom[1]), float(self._odom[2]))

    @property
    def time(self) -> float:
        """Simulated time (s) since construction; monotonic across resets."""
        return self._time_ns * 1e-9

    @property
    def time_ns(self) -> int:
        """Simulated time in integer nanoseconds."""
        return self._time_ns

    @property
    def odom_covariance(self) -> np.ndarray:
        """float64[3, 3] covariance of the odometry pose accumulated since the last reset."""
        return self._odom_cov.copy()

    # --------------------------------------------------------------------------------------- public
    def reconfigure(self, config: SimConfig) -> None:
        """Apply a new configuration at run time (action sizes, speeds, noise levels).

        Raises:
            SimError: the configuration is invalid or changes a read-only field (map, backend, seed, ...).
        """
        config.validate()
        for name, meta in SimConfig.describe().items():
            if meta["read_only"] and getattr(config, name) != getattr(self.config, name):
                raise SimError(f"config {name} is read-only (fixed when the simulator starts)")
        self.config = config
        self.sonar_cone_width = config.sonar_cone_width
        self.sonar_min_range = config.sonar_min_range
        self.sonar_max_range = config.sonar_max_range
        self._alphas = np.array([config.odom_alpha1, config.odom_alpha2, config.odom_alpha3, config.odom_alpha4])
        self._setup_rays()
        if self._drive is not None:
            self._drive.cfg = config

    def get_state(self) -> dict:
        """JSON-able state of the random streams and the clock (kinematic backend), for :meth:`set_state`.

        Together with a reset right after :meth:`set_state`, a restored simulator continues exactly as the
        original would have from its next reset (the pose itself is not kept: a reset replaces it).

        Raises:
            SimError: the dynamic backend (its physics state is not captured).
        """
        if self._drive is not None:
            raise SimError("get_state: only the kinematic backend can be saved")
        rngs = (self._rng_reset, self._rng_act, self._rng_odom, self._rng_sonar)
        return {"rngs": [r.bit_generator.state for r in rngs], "time_ns": int(self._time_ns), "step": int(self.step)}

    def set_state(self, state: dict) -> None:
        """Restore what :meth:`get_state` returned (then :meth:`reset` before acting)."""
        for r, st in zip((self._rng_reset, self._rng_act, self._rng_odom, self._rng_sonar), state["rngs"], strict=True):
            r.bit_generator.state = st
        self._time_ns, self.step = int(state["time_ns"]), int(state["step"])
        self._has_pose = False

    def reset(self, pose: Pose2D | None = None) -> ActionResult:
        """Place the robot at ``pose`` or at a random collision-free pose; odometry restarts there.

        Raises:
            SimError: ``pose`` is outside the map or touches a wall, or no free pose can be found.
        """
        w = self._world
        if pose is None:
            pose = self._random_free_pose()
        else:
            x, y, th = float(pose.x), float(pose.y), float(pose.theta)
            if not all(math.isfinite(v) for v in (x, y, th)):
                raise SimError(f"reset pose ({x}, {y}, {th}) is not finite")
            if not bool(self.map.contains(x, y)):
                raise SimError(f"reset pose ({x:.3f}, {y:.3f}) is outside the map")
            pose = Pose2D(x, y, wrap_angle(th))
            if w.collides(pose.x, pose.y, pose.theta):
                raise SimError(f"reset pose ({pose.x:.3f}, {pose.y:.3f}, {pose.theta:.3f}) is in collision with a wall")
        if self._drive is not None:
            self._true = self._drive.reset(pose.x, pose.y, pose.theta)
        else:
            self._true = (pose.x, pose.y, pose.theta)
        self._odom = np.array(self._true, dtype=np.float64)
        self._odom_cov = np.zeros((3, 3))
        self.step = 0
        self._has_pose = True
        self._advance(self.config.sensing_time)
        return self._result(False, -1)

    def execute(self, action: int) -> ActionResult:
        """Run one macro-action to completion (or to the first contact) and sense.

        Raises:
            SimError: unknown action code.
        """
        try:
            act = MacroAction(int(action))
        except (ValueError, TypeError):
            raise SimError(
                f"unknown action code {action!r} (expected 0..3: AHEAD, BACK, TURN_LEFT, TURN_RIGHT)"
            ) from None
        if not self._has_pose:
            self.reset()
        before = self._true
        if self._drive is not None:  # odometry measures the wheel encoders (slip included)
            self._true, bumped, duration, encoder_pose = self._drive.execute(act)
            self._update_odometry(before, encoder_pose)
        else:  # the kinematic robot does not slip: its encoders measure the true motion
            self._true, bumped, duration = self._kinematic(act)
            self._update_odometry(before, self._true)
        self.step += 1
        self._advance(duration + self.config.sensing_time)
        return self._result(bumped, int(act))

    def sense(self, noise: bool = True) -> np.ndarray:
        """Return the 8 sonar ranges (m) at the current true pose (``noise=False``: the exact cone minima)."""
        x, y, th = self._true
        if self.config.query_engine == "boxes":
            ranges = kernels.sonar_cone_ranges(
                x,
                y,
                th,
                self._ray_starts_xy,
                self._ray_dirs_local,
                self.config.rays_per_cone,
                self.sonar_max_range,
                self._world.boxes,
            )
        else:
            ranges = self._sense_pybullet(x, y, th)
        if not noise:
            return np.clip(ranges, self.sonar_min_range, self.sonar_max_range)
        cfg = self.config
        return kernels.apply_sonar_noise(
            ranges,
            self._rng_sonar.standard_normal(8),
            self._rng_sonar.random(8),
            cfg.sonar_noise_std,
            cfg.sonar_dropout_prob,
            self.sonar_min_range,
            self.sonar_max_range,
        )

    def _sense_pybullet(self, x: float, y: float, th: float) -> np.ndarray:
        c, s = math.cos(th), math.sin(th)
        starts = self._ray_starts_local @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        starts[:, 0] += x
        starts[:, 1] += y
        dirs = self._ray_dirs_local @ np.array([[c, s], [-s, c]])
        ends = starts.copy()
        ends[:, :2] += dirs * self.sonar_max_range
        frac = self._world.cast_rays(starts, ends).reshape(8, -1).min(axis=1)
        return frac * self.sonar_max_range

    def close(self) -> None:
        """Release the pybullet client (idempotent)."""
        self._world.close()

    def __enter__(self) -> Simulator:  # noqa: PYI034 - typing.Self needs Python 3.11+ everywhere
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------------------------- internals
    def _setup_rays(self) -> None:
        k = self.config.rays_per_cone
        offsets = np.linspace(-0.5, 0.5, k) * self.sonar_cone_width if k > 1 else np.zeros(1)
        angles = (self.sonar_mounts[:, 2:3] + offsets[None, :]).ravel()
        starts = np.repeat(self.sonar_mounts[:, :2], k, axis=0)
        self._ray_starts_local = np.column_stack([starts, np.full(len(starts), robot.SONAR_HEIGHT)])
        self._ray_dirs_local = np.ascontiguousarray(np.column_stack([np.cos(angles), np.sin(angles)]))
        self._ray_starts_xy = np.ascontiguousarray(starts)

    def _advance(self, seconds: float) -> None:
        self._time_ns += max(1, round(seconds * 1e9))

    def _result(self, bumped: bool, action: int) -> ActionResult:
        return ActionResult(
            bumped=bool(bumped),
            step=self.step,
            time=self.time,
            true_pose=self.true_pose,
            odom_pose=self.odom_pose,
            ranges=self.sense(),
            odom_covariance=self._odom_cov.copy(),
            action=action,
            time_ns=self._time_ns,
        )

    def _update_odometry(self, before, after) -> None:
        """Dead reckoning: the odometry model of :mod:`haql_sim.odometry` (fused kernel)."""
        self._odom, self._odom_cov = kernels.odometry_step(
            np.array(before, dtype=np.float64),
            np.array(after, dtype=np.float64),
            self._odom,
            self._odom_cov,
            self._alphas,
            self._rng_odom.standard_normal(3),
        )

    def _random_free_pose(self) -> Pose2D:
        m, w = self.map, self._world
        need = robot.CIRCUMSCRIBED_RADIUS + self.config.reset_clearance
        ox, oy = m.origin
        for _ in range(100_000):
            x = ox + self._rng_reset.random() * m.width
            y = oy + self._rng_reset.random() * m.height
            th = wrap_angle(self._rng_reset.uniform(-math.pi, math.pi))
            if w.clearance_at(x, y) >= need and not w.collides(x, y, th):
                return Pose2D(float(x), float(y), float(th))
        raise SimError(f"{m.source or 'map'}: no collision-free pose with {need:.2f} m clearance found")

    def _kinematic(self, act: MacroAction):
        """Sweep the body along the commanded path; stop at the first contact (bisection)."""
        cfg, w = self.config, self._world
        x0, y0, t0 = self._true
        dh = cfg.actuation_heading_std * self._rng_act.standard_normal()
        translating = act.translation != 0
        if translating:
            d = max(0.0, cfg.step_distance + cfg.actuation_distance_std * self._rng_act.standard_normal())
            sign, turn = float(act.translation), 0.0
        else:
            d, sign, turn = 0.0, 0.0, act.rotation * cfg.turn_angle
        radius = w.stop_radius(cfg.translation_stop, x0, y0) if translating else 0.0
        if cfg.query_engine == "boxes":
            s_free, dx, dy, dt, length = kernels.macro_action_motion(
                x0,
                y0,
                t0,
                sign,
                d,
                dh,
                turn,
                cfg.substep_distance,
                cfg.substep_angle,
                cfg.contact_tolerance,
                robot.BODY_LENGTH / 2,
                robot.BODY_WIDTH / 2,
                radius,
                w.clearance,
                w.map.origin[0],
                w.map.origin[1],
                w.map.resolution,
                w.boxes,
            )
        else:
            s_free, dx, dy, dt, length = self._pybullet_motion(x0, y0, t0, sign, d, dh, turn, radius)
        bumped = s_free < 1.0
        x, y, t = x0 + s_free * dx, y0 + s_free * dy, t0 + s_free * dt
        if translating:
            duration = _profile_time(s_free * length, cfg.linear_speed, cfg.linear_accel)
        else:
            duration = _profile_time(s_free * abs(dt), cfg.angular_speed, cfg.angular_accel)
        return (x, y, wrap_angle(t)), bumped, duration

    def _pybullet_motion(self, x0, y0, t0, sign, d, dh, turn, radius):
        """:func:`kernels.macro_action_motion` with pybullet contact queries (the reference engine)."""
        cfg, w = self.config, self._world
        if sign != 0.0:
            h = t0 + dh / 2
            dx, dy, dt = sign * d * math.cos(h), sign * d * math.sin(h), dh
            length, sweep = d, d
            n = max(1, math.ceil(d / cfg.substep_distance))
        else:
            dx, dy, dt = 0.0, 0.0, turn + dh
            length, sweep = abs(dt) * robot.CIRCUMSCRIBED_RADIUS, 0.0
            n = max(1, math.ceil(abs(dt) / cfg.substep_angle))
        if w.clearance_at(x0, y0) > robot.CIRCUMSCRIBED_RADIUS + sweep + 0.01:
            return 1.0, dx, dy, dt, length  # the whole motion stays clear of every wall

        def hits(s: float) -> bool:
            x, y, t = x0 + s * dx, y0 + s * dy, t0 + s * dt
            return bool(kernels.disc_hits_boxes(x, y, radius, w.boxes)) if radius > 0.0 else w.collides(x, y, t)

        s_prev = 0.0
        for k in range(1, n + 1):
            s = k / n
            if hits(s):
                lo, hi = s_prev, s
                while (hi - lo) * length > cfg.contact_tolerance:
                    mid = 0.5 * (lo + hi)
                    if hits(mid):
                        hi = mid
                    else:
                        lo = mid
                return lo, dx, dy, dt, length
            s_prev = s
        return 1.0, dx, dy, dt, length


def _default_map_path() -> Path:
    from .arena import default_map_path

    return default_map_path()
