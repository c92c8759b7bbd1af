"""The simulated robot: ``haql_sim`` simulator core + ``haql_localization`` MCL core, in lockstep.

This is the in-process counterpart of the node graph (ARCHITECTURE.md, "One action, in lockstep"):

1. ``Simulator.execute(action)`` runs the macro-action and senses (sonar + odometry + ground truth, one stamp);
2. ``MonteCarloLocalization.update(odom_pose, ranges, stamp_ns=stamp)`` updates on that odometry/sonar pair, as
   the mcl node reads them from the messages (:func:`as_transmitted`), with the randomness keyed by the stamp;
3. the learner receives the estimate with that stamp.

On every reset the simulator samples a random collision-free pose (Sec. 6.3: "The robot starts each
training episode from a random pose") and localization is re-initialised globally, as a real robot that
was carried to a new place would need; the first estimate comes from the reset's sonar reading.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from haql_core.robot import quaternion_to_yaw, yaw_to_quaternion

from .environment import IdealizedRobot, Observation

__all__ = [
    "SimulatedRobot",
    "SimulatedRobotConfig",
    "as_transmitted",
    "geometry_as_transmitted",
    "make_environment",
    "particle_bounds",
]


def _f32(values) -> np.ndarray:
    return np.asarray(values, dtype=np.float64).astype(np.float32).astype(np.float64)


def as_transmitted(odom_pose, ranges) -> tuple[tuple[float, float, float], np.ndarray]:
    """Odometry and sonar ranges exactly as the mcl node reads them from the simulator's messages.

    nav_msgs/Odometry carries the heading as a quaternion (``haql_core.robot.yaw_to_quaternion``), read back
    with ``haql_core.robot.quaternion_to_yaw`` (both through ``haql_ros.conversions``); haql_msgs/SonarArray
    carries float32 ranges. Feeding the filter these values makes the in-process driver bit-identical to the
    graph (tests/learner/test_graph.py).
    """
    theta = quaternion_to_yaw(*yaw_to_quaternion(odom_pose.theta))
    return (float(odom_pose.x), float(odom_pose.y), theta), _f32(ranges)


def geometry_as_transmitted(mounts, cone_width, min_range, max_range):
    """Sonar geometry (mounts (n, 3), cone, range limits) quantized to SonarArray's float32 fields."""
    return (_f32(mounts), float(_f32(cone_width)), float(_f32(min_range)), float(_f32(max_range)))


@dataclass(frozen=True)
class SimulatedRobotConfig:
    """Simulator and localization parameters of the simulated robot.

    Attributes:
        sim_seed: seed of the simulator's random streams.
        mcl_seed: seed of the particle filter.
        particles: MCL particle count (10,000 in Sec. 6.3).
        map_yaml: map_server yaml of the arena; empty = the simulator's default arena.
        sim_overrides: extra ``haql_sim.core.SimConfig`` fields (name -> value).
        mcl_overrides: extra ``haql_localization.core.MclConfig`` fields (name -> value).
        localization: ``"mcl"`` (the particle filter) or ``"truth"`` (estimate = true pose; the graph tests'
            stand-in for the mcl node).
    """

    sim_seed: int = 0
    mcl_seed: int = 0
    particles: int = 10000
    map_yaml: str = ""
    sim_overrides: tuple = ()
    mcl_overrides: tuple = ()
    localization: str = "mcl"


def _fields(cls) -> set[str]:
    import dataclasses

    return {f.name for f in dataclasses.fields(cls)}


class SimulatedRobot:
    """:class:`~haql_learner.core.environment.RobotEnvironment` backed by the simulator and MCL cores."""

    def __init__(self, config: SimulatedRobotConfig):
        """Create the simulator and the particle filter (imports are local: the cores are optional)."""
        from haql_localization.core import (
            MclConfig,
            MonteCarloLocalization,
            SonarGeometry,
        )
        from haql_sim.core import SimConfig, Simulator

        if config.localization not in ("mcl", "truth"):
            raise ValueError(f"localization must be 'mcl' or 'truth', got {config.localization!r}")
        self.perfect = config.localization == "truth"
        sim_kw = dict(config.sim_overrides)
        sim_kw.update(seed=int(config.sim_seed))
        if config.map_yaml:
            sim_kw["map_yaml"] = config.map_yaml
        self.sim = Simulator(SimConfig(**sim_kw))
        s = self.sim
        s.reset()  # as the simulator node does at start-up, so both drivers draw the same reset poses
        geometry = SonarGeometry(
            *geometry_as_transmitted(s.sonar_mounts, s.sonar_cone_width, s.sonar_min_range, s.sonar_max_range)
        )
        mcl_kw = dict(config.mcl_overrides)
        names = _fields(MclConfig)
        for key, value in (("seed", int(config.mcl_seed)), *particle_bounds(config.particles).items()):
            if key in names and key not in mcl_kw:
                mcl_kw[key] = value
        self.mcl = None if self.perfect else MonteCarloLocalization(s.map, geometry, MclConfig(**mcl_kw))

    def _observe(self, r, reset: bool) -> Observation:
        t = r.true_pose
        if self.perfect:
            truth = (float(t.x), float(t.y), float(t.theta))
            return Observation(estimate=truth, truth=truth, bumped=bool(r.bumped), stamp_ns=int(r.time_ns))
        if reset:
            self.mcl.global_localization()  # forgets the last odometry: the reset's jump is not a motion
        odom, ranges = as_transmitted(r.odom_pose, r.ranges)
        est = self.mcl.update(odom, ranges, stamp_ns=int(r.time_ns))
        return Observation(
            estimate=(float(est.x), float(est.y), float(est.theta)),
            truth=(float(t.x), float(t.y), float(t.theta)),
            bumped=bool(r.bumped),
            stamp_ns=int(r.time_ns),
        )

    def get_state(self) -> dict:
        """State to continue from at an episode boundary: the simulator's streams and clock.

        The filter needs nothing: every reset re-initialises it globally and its randomness is keyed by the
        sensor stamps (:meth:`MonteCarloLocalization.update`).
        """
        return {"sim": self.sim.get_state()}

    def set_state(self, state: dict) -> None:
        """Restore :meth:`get_state` (the next call must be :meth:`reset`)."""
        self.sim.set_state(state["sim"])

    def reset(self) -> Observation:
        """Random pose, global re-initialisation of MCL, first estimate."""
        return self._observe(self.sim.reset(), reset=True)

    def step(self, action: int) -> Observation:
        """Execute the macro-action, update MCL on its odometry/sonar pair."""
        return self._observe(self.sim.execute(int(action)), reset=False)

    def close(self) -> None:
        """Release the simulator (pybullet client)."""
        self.sim.close()


def particle_bounds(particles: int) -> dict:
    """MCL particle bounds of a ``--particles N`` option: at most N, at least min(N, MclConfig's 500)."""
    from haql_localization.core import MclConfig

    return {"max_particles": int(particles), "min_particles": min(int(particles), MclConfig.min_particles)}


def make_environment(
    kind: str,
    sim_seed: int,
    mcl_seed: int,
    particles: int = 10000,
    map_yaml: str = "",
    walls=(),
    sim: dict | None = None,
):
    """The robot environment of a session.

    ``sim``: simulator + MCL; ``sim-truth``: simulator with the true pose as estimate; ``ideal``: the
    idealized empty box of :class:`IdealizedRobot` (perfect localization, no simulator); ``ideal-arena``: the
    same model with the wall rectangles of haql_sim's default arena. ``sim``: SimConfig fields for the simulator.
    """
    if kind == "ideal":
        return IdealizedRobot(np.random.default_rng(sim_seed), walls=walls)
    if kind == "ideal-arena":
        from haql_sim.arena import default_arena_walls

        return IdealizedRobot(np.random.default_rng(sim_seed), walls=default_arena_walls())
    if kind in ("sim", "sim-truth"):
        return SimulatedRobot(
            SimulatedRobotConfig(
                sim_seed=sim_seed,
                mcl_seed=mcl_seed,
                particles=particles,
                map_yaml=map_yaml,
                sim_overrides=tuple((sim or {}).items()),
                localization="truth" if kind == "sim-truth" else "mcl",
            )
        )
    raise ValueError(f"unknown environment {kind!r} (expected sim, sim-truth, ideal or ideal-arena)")
