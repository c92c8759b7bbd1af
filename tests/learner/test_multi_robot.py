"""The multi-robot graph (issue 14): one simulator, mcl, heuristic and learner process host every session, each
under its namespace ``ALGORITHM/sNN``, several sessions in flight.

* per-session episodes equal the in-process driver's for the same seeds, and a run of the same sessions one at a
  time (``--concurrency 1``, fresh nodes per session in the root namespace);
* every session's messages are in the bag under its namespace and decode with mcap_ros2's decoder (no rclpy);
* killing a node mid-run stops the run with one line naming it (and the sessions in flight), the bag readable;
* the hosting services refuse bad robot names and unknown robots in one line.
"""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("haql_msgs")

from procutil import descendants, kill_child_and_finish, started
from smallmap import GEOMETRY, launch_cmd, write_small_map

from haql_learner.core.learner import LearnerConfig
from haql_learner.core.session import robot_session_seeds, run_session
from haql_learner.core.simulated import SimulatedRobot, SimulatedRobotConfig
from haql_learner.core.state import geometry_from_values

pytestmark = pytest.mark.timeout(300)

SEED, EPISODES, CAP, PARTICLES, SESSIONS = 5, 3, 120, 2000, 3


def _in_process(alg: str, session: int, map_yaml: Path) -> list[int]:
    lss, sim_seed, mcl_seed = robot_session_seeds(SEED, session)
    env = SimulatedRobot(
        SimulatedRobotConfig(sim_seed=sim_seed, mcl_seed=mcl_seed, map_yaml=str(map_yaml), particles=PARTICLES)
    )
    space, goal = geometry_from_values(GEOMETRY)
    cfg = LearnerConfig(algorithm=alg, episodes=EPISODES, max_steps=CAP, visit_threshold=1.0)
    try:
        res = run_session(env, cfg, np.random.default_rng(lss), session=session, space=space, goal=goal)
    finally:
        env.close()
    return res.steps.tolist()


def _bag_steps(bag: Path) -> tuple[dict, dict]:
    """({(alg, session): steps per episode} from the episode summaries, {topic: message count}) of a bag,
    decoded with mcap's reader and mcap_ros2's decoder."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    steps: dict = {}
    counts: dict = {}
    with open(bag, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic.endswith("/episode_summary"):
                ns = channel.topic.rsplit("/", 1)[0]
                assert ns == f"/{msg.algorithm}/s{msg.session:02d}", (channel.topic, msg.algorithm, msg.session)
                steps.setdefault((msg.algorithm, int(msg.session)), {})[int(msg.episode)] = int(msg.steps)
    return {k: [v[e] for e in sorted(v)] for k, v in steps.items()}, counts


def test_sessions_in_flight_match_the_in_process_driver_and_one_at_a_time(tmp_path):
    y = write_small_map(tmp_path / "map")
    extra = ["--particles", str(PARTICLES), "--set", "visit_threshold=1.0"]
    bag = tmp_path / "bags" / "many.mcap"
    cmd = launch_cmd(y, bag, "haql,q", EPISODES, CAP, SEED, *extra, "--concurrency", "3", sessions=SESSIONS)
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "3 in flight" in r.stdout
    steps, counts = _bag_steps(bag)
    runs = [(alg, k) for alg in ("haql", "q") for k in range(SESSIONS)]
    assert sorted(steps) == sorted(runs)
    for alg, k in runs:
        assert steps[(alg, k)] == _in_process(alg, k, y), (alg, k)
        ns = f"/{alg}/s{k:02d}"
        n_steps = sum(steps[(alg, k)])
        assert counts[f"{ns}/learning_step"] == n_steps  # nothing lost, under the session's namespace
        # one reading per action and per reset (the first reset may be published twice: republish)
        for topic in ("odom", "sonar", "ground_truth", "mcl_pose"):
            assert n_steps + EPISODES <= counts[f"{ns}/{topic}"] <= n_steps + EPISODES + 1, (ns, topic)
    assert "/tf" in counts and "/tf_static" in counts and "/clock" not in counts  # every world has its own time

    one_bag = tmp_path / "bags" / "one.mcap"
    cmd = launch_cmd(y, one_bag, "q", EPISODES, CAP, SEED, *extra, "--concurrency", "1", sessions=2)
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stdout + r.stderr
    from haql_learner.core.bag import load_bag
    from haql_learner.core.metrics import steps_matrix

    ids, m = steps_matrix(load_bag(one_bag).episodes, "q")
    assert ids == [0, 1] and [m[0].tolist(), m[1].tolist()] == [steps[("q", 0)], steps[("q", 1)]]


def test_killed_node_stops_a_multi_robot_run_naming_it(tmp_path):
    y = write_small_map(tmp_path / "map")
    bag = tmp_path / "bags" / "kill.mcap"
    cmd = launch_cmd(y, bag, "q", 3, 100000, SEED, "--particles", "500", "--concurrency", "2", sessions=2)
    with started(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as proc:
        progress = bag.parent / "kill_logs" / "progress.txt"
        deadline = time.monotonic() + 120
        victim = None
        while time.monotonic() < deadline and victim is None:
            time.sleep(0.5)
            if progress.exists() and len(progress.read_text().splitlines()) > 1:  # sessions in flight
                for c in descendants(proc.pid):
                    if "localization/mcl" in Path(f"/proc/{c}/cmdline").read_bytes().decode(errors="replace"):
                        victim = c
        assert victim is not None, "the mcl node never ran"
        out, err = kill_child_and_finish(proc, victim)
    assert proc.returncode == 1, out + err
    lines = [s for s in err.strip().splitlines() if s.startswith("haql-launch: error")]
    assert len(lines) == 1, err
    assert "node mcl exited" in lines[0] and "sessions in flight: q/s0" in lines[0], lines[0]
    from mcap.reader import make_reader

    with open(bag, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics.message_count > 0


def test_simulator_hosts_robots_under_their_namespaces_and_refuses_bad_names(ros, tmp_path):
    from haql_msgs.srv import AddRobot, ExecuteAction, RemoveRobot
    from haql_ros.qos import RELIABLE
    from haql_ros.service import call_service
    from nav_msgs.msg import Odometry

    y = write_small_map(tmp_path / "map")
    node = ros.run("haql_sim", "simulator", "--ros-args", "-p", "host_robots:=true", "-p", f"map_yaml:={y}")
    add = ros.wait_for_service(AddRobot, "/simulator/add_robot", timeout=40.0, watch=[node])
    remove = ros.wait_for_service(RemoveRobot, "/simulator/remove_robot")

    def call(client, request):
        return call_service(client, request, ros.executor, 20.0)

    for bad in ("", "/abs", "1x", "a//b"):
        res = call(add, AddRobot.Request(name=bad, seed=1))
        assert not res.success and "robot name" in res.message, (bad, res.message)
    assert call(add, AddRobot.Request(name="q/s00", seed=1)).success
    res = call(add, AddRobot.Request(name="q/s00", seed=2))
    assert not res.success and "exists already" in res.message
    odom = ros.collect(Odometry, "/q/s00/odom", RELIABLE)
    act = ros.wait_for_service(ExecuteAction, "/q/s00/execute_action")
    ros.wait_for_publisher_match(odom.subscription)
    res = call(act, ExecuteAction.Request(action=ExecuteAction.Request.AHEAD))
    assert res.success and res.step == 1
    ros.wait_until(lambda: len(odom) > 0, "odometry of robot q/s00", timeout=10.0)
    assert (odom[0].header.frame_id, odom[0].child_frame_id) == ("q/s00/odom", "q/s00/base_link")
    res = call(remove, RemoveRobot.Request(name="q/s09"))
    assert not res.success and "no robot" in res.message
    assert call(remove, RemoveRobot.Request(name="q/s00")).success
    ros.wait_until(lambda: not act.service_is_ready(), "the removed robot's services to go", timeout=10.0)
    assert node.alive


def test_robot_bench_multi_session_mode_reports_each_concurrency(tmp_path, capsys):
    import json

    from haql_learner.cli.bench import main

    out = tmp_path / "bench.json"
    args = ["--sessions", "2", "--concurrency", "2", "--episodes", "1", "--max-steps", "40", "--particles", "1000"]
    assert main([*args, "--out", str(out)]) == 0
    r = json.loads(out.read_text())
    assert sorted(r["in_process"]["steps"]) == ["q/0", "q/1"]
    (row,) = r["graph"]
    assert row["concurrency"] == 2 and row["same_steps"]
    assert row["graph"]["sessions"] == r["in_process"]["steps"]
    assert row["graph"]["actions"] == sum(sum(v) for v in r["in_process"]["steps"].values())
    assert set(row["graph"]["cpu_ms_per_action"]) == {"simulator", "mcl", "heuristic", "learner", "recorder"}
    assert "graph, concurrency 2:" in capsys.readouterr().out
