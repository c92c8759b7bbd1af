"""Simulator core (no ROS): macro-actions, contacts, sonar, odometry noise, resets, backends, determinism."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from haql_core.robot import MacroAction, Pose2D
from haql_sim.core import (
    SimConfig,
    SimError,
    Simulator,
    config_from_dict,
)

from haql_sim import robot

EXACT = {"actuation_distance_std": 0.0, "actuation_heading_std": 0.0}
CENTRE = Pose2D(5.0, 5.0, 0.3)  # free space in the default arena (>= 0.9 m from every wall)
OPEN = Pose2D(4.5, 4.8, 2.5)  # heading into the open middle-left of the arena (room for several steps)


def _ang(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


@pytest.fixture(scope="module")
def sim():
    s = Simulator(SimConfig(seed=0, **EXACT))
    yield s
    s.close()


def test_ahead_and_back_move_one_step(sim):
    sim.reset(CENTRE)
    r = sim.execute(MacroAction.AHEAD)
    assert not r.bumped and r.step == 1
    assert r.true_pose.x == pytest.approx(5.0 + 0.5 * math.cos(0.3), abs=1e-9)
    assert r.true_pose.y == pytest.approx(5.0 + 0.5 * math.sin(0.3), abs=1e-9)
    assert r.true_pose.theta == pytest.approx(0.3, abs=1e-12)
    r = sim.execute(MacroAction.BACK)
    assert (r.true_pose.x, r.true_pose.y) == pytest.approx((5.0, 5.0), abs=1e-9) and r.step == 2


def test_turns_change_heading_by_turn_angle(sim):
    sim.reset(CENTRE)
    r = sim.execute(MacroAction.TURN_LEFT)
    assert r.true_pose.theta == pytest.approx(0.65, abs=1e-12)
    assert (r.true_pose.x, r.true_pose.y) == (5.0, 5.0)
    r = sim.execute(MacroAction.TURN_RIGHT)
    r = sim.execute(MacroAction.TURN_RIGHT)
    assert r.true_pose.theta == pytest.approx(-0.05, abs=1e-12)


def test_heading_wraps_to_minus_pi_pi(sim):
    sim.reset(Pose2D(5.0, 5.0, 3.0))
    r = sim.execute(MacroAction.TURN_LEFT)
    assert -math.pi < r.true_pose.theta <= math.pi
    assert r.true_pose.theta == pytest.approx(3.35 - 2 * math.pi, abs=1e-12)


@pytest.mark.parametrize("engine", ["boxes", "pybullet"])
def test_wall_stops_robot_at_contact(engine):
    with Simulator(SimConfig(query_engine=engine, translation_stop="contact", **EXACT)) as s:
        # facing the west outer wall (inner face x = 0.1): the front is 0.2225 m ahead of the axle
        s.reset(Pose2D(0.6, 1.5, math.pi))
        r = s.execute(MacroAction.AHEAD)
        assert r.bumped
        front = r.true_pose.x - robot.BODY_LENGTH / 2
        assert 0.1 <= front <= 0.1 + 2 * s.config.contact_tolerance
        again = s.execute(MacroAction.AHEAD)  # pressed against the wall: no further motion
        assert again.bumped and again.true_pose == r.true_pose
        assert again.time > r.time  # time still advances
        back = s.execute(MacroAction.BACK)
        assert not back.bumped and back.true_pose.x == pytest.approx(r.true_pose.x + 0.5, abs=1e-9)


def test_engines_give_identical_trajectories():
    trajs = []
    for engine in ("boxes", "pybullet"):
        with Simulator(SimConfig(seed=5, query_engine=engine)) as s:
            s.reset(Pose2D(1.0, 1.0, 0.0))
            acts = np.random.default_rng(1).integers(0, 4, 400)
            trajs.append(np.array([[*s.execute(int(a)).true_pose.as_array(), s.step] for a in acts]))
            assert s.sense(noise=False) == pytest.approx(s._sense_pybullet(*s._true))
    assert np.array_equal(trajs[0], trajs[1])


def test_sonar_reads_known_wall_within_noise():
    cfg = SimConfig(sonar_noise_std=0.02, sonar_dropout_prob=0.05, rays_per_cone=1, **EXACT)
    with Simulator(cfg) as s:
        s.reset(Pose2D(2.0, 1.5, math.pi))  # facing the west wall (x = 0.1); nearest other wall: y = 0.1
        mx, _, a = s.sonar_mounts[3]  # the +10 deg beam (the robot faces -x)
        sx = 2.0 - mx  # mount position in the world (theta = pi)
        expected = (sx - 0.1) / math.cos(a)
        exact = s.sense(noise=False)
        assert exact[3] == pytest.approx(expected, abs=1e-9)
        reads = np.array([s.sense()[3] for _ in range(4000)])
        echo = reads < s.sonar_max_range
        assert np.mean(~echo) == pytest.approx(0.05, abs=0.015)
        assert np.mean(reads[echo]) == pytest.approx(expected, abs=0.003)
        assert np.std(reads[echo]) == pytest.approx(0.02, rel=0.1)


def test_sonar_cone_shortest_ray_wins():
    with Simulator(SimConfig(rays_per_cone=5, sonar_noise_std=0.0, sonar_dropout_prob=0.0, **EXACT)) as s:
        s.reset(Pose2D(2.0, 1.5, math.pi))
        mx, _, a = s.sonar_mounts[3]
        half = s.sonar_cone_width / 2
        best = min(a - half, a + half, key=abs) if abs(a) > half else 0.0
        assert s.sense(noise=False)[3] == pytest.approx((2.0 - mx - 0.1) / math.cos(best), abs=1e-9)
        assert s.sense()[3] == pytest.approx(s.sense(noise=False)[3])


def test_odometry_error_statistics_match_config():
    a1, a2, a3, a4 = 0.01, 0.004, 0.008, 0.002
    cfg = SimConfig(seed=2, odom_alpha1=a1, odom_alpha2=a2, odom_alpha3=a3, odom_alpha4=a4, **EXACT)
    n = 3000
    with Simulator(cfg) as s:
        along, head, turn = [], [], []
        for _ in range(n):
            s.reset(CENTRE)
            r = s.execute(MacroAction.AHEAD)
            o, t = r.odom_pose, r.true_pose
            along.append((o.x - 5.0) * math.cos(0.3) + (o.y - 5.0) * math.sin(0.3) - 0.5)
            head.append(_ang(o.theta - t.theta))
            s.reset(CENTRE)
            r = s.execute(MacroAction.TURN_LEFT)
            turn.append(_ang(r.odom_pose.theta - r.true_pose.theta))
        cov = r.odom_covariance
    # AHEAD 0.5 m: var(trans) = a3 t^2; heading error = rot1 + rot2 noise: 2 a2 t^2
    assert np.var(along) == pytest.approx(a3 * 0.25, rel=0.12)
    assert np.var(head) == pytest.approx(2 * a2 * 0.25, rel=0.12)
    assert abs(np.mean(along)) < 4 * math.sqrt(a3 * 0.25 / n)
    # TURN 0.35 rad: var(theta) = a1 rot^2 (pure rotation: rot1 = 0, rot2 = 0.35)
    assert np.var(turn) == pytest.approx(a1 * 0.35**2, rel=0.12)
    assert cov[2, 2] == pytest.approx(a1 * 0.35**2, rel=0.3)  # evaluated at the noisy odometry increment


def test_odometry_drifts_but_truth_does_not_with_zero_noise():
    cfg = SimConfig(odom_alpha1=0.0, odom_alpha2=0.0, odom_alpha3=0.0, odom_alpha4=0.0)
    with Simulator(cfg) as s:
        s.reset()
        for a in np.random.default_rng(0).integers(0, 4, 200):
            r = s.execute(int(a))
            assert r.odom_pose.as_array() == pytest.approx(r.true_pose.as_array(), abs=1e-9)
    with Simulator(SimConfig()) as s:
        s.reset(CENTRE)
        for _ in range(20):
            r = s.execute(MacroAction.TURN_LEFT)
        assert abs(_ang(r.odom_pose.theta - r.true_pose.theta)) > 1e-4


def test_random_reset_never_in_collision():
    import pybullet as pb

    need = robot.CIRCUMSCRIBED_RADIUS
    with Simulator(SimConfig(seed=0)) as s:
        w = s._world
        for seed in range(300):
            s._rng_reset = np.random.default_rng(seed)
            p = s.reset().true_pose
            assert s.map.is_free(p.x, p.y)
            w.place(p.x, p.y, p.theta)
            gaps = [
                q[8]
                for wall in w.wall_ids
                for q in pb.getClosestPoints(w.robot_id, wall, 0.2, physicsClientId=w.client)
            ]
            assert not gaps or min(gaps) >= s.config.reset_clearance - 1e-6, (seed, p)
            assert w.clearance_at(p.x, p.y) >= need


def test_reset_given_pose_in_wall_or_outside_is_an_error(sim):
    with pytest.raises(SimError, match="collision"):
        sim.reset(Pose2D(0.2, 5.0, 0.0))
    with pytest.raises(SimError, match="outside the map"):
        sim.reset(Pose2D(12.0, 5.0, 0.0))
    r = sim.reset(Pose2D(5.0, 5.0, 7.0))  # heading wrapped
    assert r.true_pose.theta == pytest.approx(7.0 - 2 * math.pi) and r.odom_pose == r.true_pose and r.step == 0


def test_unknown_action_code_is_an_error(sim):
    with pytest.raises(SimError, match="unknown action code 4"):
        sim.execute(4)


def test_same_seed_same_run_other_seed_other_run():
    def run(seed):
        with Simulator(SimConfig(seed=seed)) as s:
            s.reset()
            rs = [s.execute(a % 4) for a in range(60)]
            return np.array([[*r.true_pose.as_array(), *r.odom_pose.as_array(), *r.ranges, r.time] for r in rs])

    assert np.array_equal(run(7), run(7))
    assert not np.allclose(run(7), run(8))


def test_time_advances_with_action_durations(sim):
    r0 = sim.reset(CENTRE)
    r1 = sim.execute(MacroAction.AHEAD)
    cfg = sim.config
    cruise = 0.5 / cfg.linear_speed + cfg.linear_speed / cfg.linear_accel  # trapezoid (0.5 m > v^2/a)
    assert r1.time - r0.time == pytest.approx(cruise + cfg.sensing_time, abs=1e-6)
    assert r1.time_ns > r0.time_ns


def test_backends_agree_in_free_space():
    with Simulator(SimConfig(backend="dynamic")) as dyn, Simulator(SimConfig(**EXACT)) as kin:
        for sim_ in (dyn, kin):
            sim_.reset(OPEN)
        for act in (
            MacroAction.AHEAD,
            MacroAction.TURN_LEFT,
            MacroAction.AHEAD,
            MacroAction.TURN_RIGHT,
            MacroAction.BACK,
        ):
            d, k = dyn.execute(act), kin.execute(act)
            assert not d.bumped and not k.bumped
            assert math.hypot(d.true_pose.x - k.true_pose.x, d.true_pose.y - k.true_pose.y) < 0.03
            assert abs(_ang(d.true_pose.theta - k.true_pose.theta)) < 0.03
            assert d.time == pytest.approx(k.time, rel=0.15)  # the dynamic robot also brakes and settles


def test_dynamic_backend_bumps_into_wall():
    with Simulator(SimConfig(backend="dynamic", translation_stop="contact")) as s:
        s.reset(Pose2D(0.6, 1.5, math.pi))
        r = s.execute(MacroAction.AHEAD)
        assert r.bumped
        assert r.true_pose.x - robot.BODY_LENGTH / 2 == pytest.approx(0.1, abs=0.01)
    with Simulator(SimConfig(backend="dynamic", translation_stop="turnable")) as s:  # stops while it can still turn
        s.reset(Pose2D(0.8, 1.5, math.pi))
        r = s.execute(MacroAction.AHEAD)
        assert r.bumped and r.true_pose.x - 0.1 >= robot.CIRCUMSCRIBED_RADIUS
        assert not s.execute(MacroAction.TURN_LEFT).bumped


@pytest.mark.parametrize("engine", ["boxes", "pybullet"])
def test_turnable_stop_keeps_the_robot_able_to_turn(engine):
    """translation_stop = turnable: after every stopped AHEAD/BACK next to a wall, both turns are free."""
    rng = np.random.default_rng(11)
    n_stops = 0
    with Simulator(SimConfig(query_engine=engine, translation_stop="turnable", **EXACT)) as s:
        w = s._world
        tries = 0
        while n_stops < (60 if engine == "pybullet" else 300) and tries < 20000:
            tries += 1
            x, y, th = rng.uniform(0.3, 9.7), rng.uniform(0.3, 9.7), rng.uniform(-math.pi, math.pi)
            c = w.clearance_at(x, y)
            if not robot.CIRCUMSCRIBED_RADIUS + 0.01 < c < robot.CIRCUMSCRIBED_RADIUS + 0.45 or w.collides(x, y, th):
                continue
            s.reset(Pose2D(x, y, th))
            r = s.execute(MacroAction.AHEAD if rng.random() < 0.7 else MacroAction.BACK)
            if not r.bumped:
                continue
            n_stops += 1
            p = r.true_pose
            for turn, sign in ((MacroAction.TURN_LEFT, 1.0), (MacroAction.TURN_RIGHT, -1.0)):
                s.reset(p)
                t = s.execute(turn)
                assert not t.bumped, (p, turn)
                assert _ang(t.true_pose.theta - p.theta) == pytest.approx(sign * s.config.turn_angle, abs=1e-9)
    assert n_stops >= 60


def test_contact_stop_can_pin_the_robot():
    """translation_stop = contact (the default): at a wall the rectangular body often cannot turn at all."""
    with Simulator(SimConfig(**EXACT)) as s:
        s.reset(Pose2D(0.6, 1.5, math.pi))
        r = s.execute(MacroAction.AHEAD)
        assert r.bumped
        assert s.execute(MacroAction.TURN_LEFT).bumped and s.execute(MacroAction.TURN_RIGHT).bumped
    with Simulator(SimConfig(translation_stop="turnable", **EXACT)) as s:
        s.reset(Pose2D(0.6, 1.5, math.pi))
        r = s.execute(MacroAction.AHEAD)
        assert r.bumped and r.true_pose.x - 0.1 == pytest.approx(robot.CIRCUMSCRIBED_RADIUS, abs=2e-3)
        assert not s.execute(MacroAction.TURN_LEFT).bumped


def test_get_state_set_state_continues_identically():
    with Simulator(SimConfig(seed=5)) as a, Simulator(SimConfig(seed=5)) as b:
        a.reset()
        for k in range(30):
            a.execute(k % 4)
        b.set_state(a.get_state())
        ra, rb = a.reset(), b.reset()
        assert ra.true_pose == rb.true_pose and ra.time_ns == rb.time_ns
        for k in range(40):
            ea, eb = a.execute((k * 7) % 4), b.execute((k * 7) % 4)
            assert ea.true_pose == eb.true_pose and np.array_equal(ea.ranges, eb.ranges)
            assert ea.odom_pose == eb.odom_pose


def test_bad_map_and_urdf_and_config_are_one_line_errors(tmp_path):
    bad_yaml = tmp_path / "m.yaml"
    bad_yaml.write_text("image: nothere.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(SimError, match="nothere.pgm") as e:
        Simulator(SimConfig(map_yaml=str(bad_yaml)))
    assert "\n" not in str(e.value)
    bad_urdf = tmp_path / "r.urdf"
    bad_urdf.write_text("<robot name='x'><link name='a'><broken")
    with pytest.raises(SimError, match="URDF failed to load"):
        Simulator(SimConfig(urdf=str(bad_urdf)))
    with pytest.raises(SimError, match="step_distance"):
        Simulator(SimConfig(step_distance=-1.0))
    with pytest.raises(SimError, match="backend"):
        config_from_dict({"backend": "warp"})
    with pytest.raises(SimError, match="unknown simulator parameter"):
        config_from_dict({"bogus": 1})
    assert config_from_dict({"step_distance": 1}).step_distance == 1.0


def test_reconfigure_changes_action_size_but_not_read_only_fields(sim):
    import dataclasses

    old = sim.config
    try:
        sim.reconfigure(dataclasses.replace(old, step_distance=0.25))
        sim.reset(CENTRE)
        assert sim.execute(MacroAction.AHEAD).true_pose.x == pytest.approx(5.0 + 0.25 * math.cos(0.3))
        with pytest.raises(SimError, match="read-only"):
            sim.reconfigure(dataclasses.replace(old, seed=99))
    finally:
        sim.reconfigure(old)


def test_core_imports_without_rclpy():
    code = (
        "import sys; sys.modules['rclpy'] = None\n"
        "import haql_sim, haql_sim.core, haql_sim.arena, haql_sim.kernels, haql_sim.odometry, haql_sim.world\n"
        "s = haql_sim.core.Simulator(); s.reset(); s.execute(0); print('ok')"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=False)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def test_dynamic_odometry_is_encoder_dead_reckoning():
    zero = {"odom_alpha1": 0.0, "odom_alpha2": 0.0, "odom_alpha3": 0.0, "odom_alpha4": 0.0}
    with Simulator(SimConfig(backend="dynamic", **zero)) as s:
        r0 = s.reset(OPEN)
        r = s.execute(MacroAction.AHEAD)
        o, t = r.odom_pose, r.true_pose
        # the encoders stop the action at 0.5 m (plus the braking roll-out); the body may slip a little
        odom_dist = math.hypot(o.x - r0.odom_pose.x, o.y - r0.odom_pose.y)
        assert odom_dist == pytest.approx(0.5, abs=0.01)
        assert math.hypot(t.x - r0.true_pose.x, t.y - r0.true_pose.y) == pytest.approx(odom_dist, abs=0.02)
        r = s.execute(MacroAction.TURN_LEFT)
        assert _ang(r.odom_pose.theta - o.theta) == pytest.approx(0.35, abs=0.01)


def test_readme_documents_every_parameter():
    import dataclasses
    import re
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[2] / "src" / "haql_sim" / "README.md").read_text()
    documented = set(re.findall(r"^\| `(\w+)` \|", readme, flags=re.MULTILINE))
    fields = {f.name for f in dataclasses.fields(SimConfig)}
    assert documented >= fields, fields - documented
    for name, meta in SimConfig.describe().items():  # read-only flags agree
        row = next(line for line in readme.splitlines() if line.startswith(f"| `{name}` |"))
        assert (row.split("|")[5].strip() == "yes") == meta["read_only"], name
