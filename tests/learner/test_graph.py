"""Node graph tests: the launcher runs simulator, localization stand-in, heuristic, learner and recorder as
separate processes on a small map; the bag decodes with mcap's reader and matches the in-process driver."""

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("haql_msgs")

from procutil import descendants, kill_child_and_finish, started
from smallmap import GEOMETRY, launch_cmd, write_small_map

from haql_learner.core.bag import load_bag
from haql_learner.core.session import robot_session_seeds
from haql_learner.core.learner import LearnerConfig
from haql_learner.core.metrics import steps_matrix
from haql_learner.core.session import run_session
from haql_learner.core.simulated import SimulatedRobot, SimulatedRobotConfig
from haql_learner.core.state import geometry_from_values

pytestmark = pytest.mark.timeout(240)

HELPER = Path(__file__).resolve().parent / "helpers" / "truth_localization.py"
SEED, EPISODES, CAP, PARTICLES = 3, 5, 400, 2000


def _launch_cmd(tmp_path, bag, algorithms="haql,q", cap=CAP, episodes=EPISODES, localization="truth"):
    y = write_small_map(tmp_path / "map")
    truth = ["--executable", f"mcl={HELPER}"] if localization == "truth" else []
    extra = ["--particles", str(PARTICLES), "--set", "visit_threshold=1.0", *truth]
    return launch_cmd(y, bag, algorithms, episodes, cap, SEED, *extra), y


def _in_process(alg, map_yaml, localization):
    """Steps per episode and the (episode, estimate, ground truth) of every step, in-process."""
    lss, sim_seed, mcl_seed = robot_session_seeds(SEED, 0)
    env = SimulatedRobot(
        SimulatedRobotConfig(
            sim_seed=sim_seed, mcl_seed=mcl_seed, map_yaml=str(map_yaml), particles=PARTICLES, localization=localization
        )
    )
    space, goal = geometry_from_values(GEOMETRY)
    cfg = LearnerConfig(algorithm=alg, episodes=EPISODES, max_steps=CAP, visit_threshold=1.0)
    path = []
    try:
        res = run_session(
            env,
            cfg,
            np.random.default_rng(lss),
            space=space,
            goal=goal,
            on_step=lambda r: path.append((r.episode, *r.estimate, *r.ground_truth)),
        )
    finally:
        env.close()
    return res.steps, np.asarray(path)


def test_graph_with_mcl_node_matches_in_process_driver(tmp_path):
    """The real mcl node (2,000 particles): same seed, same episodes and the same estimate at every step."""
    bag = tmp_path / "bags" / "run.mcap"
    cmd, y = _launch_cmd(tmp_path, bag, localization="mcl")
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=220)
    assert r.returncode == 0, r.stdout + r.stderr
    data = load_bag(bag, path_episodes=range(1, EPISODES + 1))  # mcap reader + decoder from the bag's schemas
    for alg in ("haql", "q"):
        ids, m = steps_matrix(data.episodes, alg)
        assert ids == [0] and m.shape == (1, EPISODES)
        steps, path = _in_process(alg, y, "mcl")
        np.testing.assert_array_equal(m[0], steps)
        for ep in range(1, EPISODES + 1):
            mine = path[path[:, 0] == ep, 1:]
            graph = data.paths[(alg, 0, ep)]
            assert graph.shape == mine.shape
            np.testing.assert_array_equal(graph[:, [0, 1, 3, 4]], mine[:, [0, 1, 3, 4]])  # x, y bit for bit
            np.testing.assert_allclose(graph[:, [2, 5]], mine[:, [2, 5]], atol=1e-12)  # heading via quaternion
    assert any(e["reached_goal"] for e in data.episodes)


def test_graph_run_records_bag_and_matches_in_process_driver(tmp_path):
    """With the perfect-localization stand-in for mcl: episodes end at the goal, the bag holds every part."""
    bag = tmp_path / "bags" / "run.mcap"
    cmd, y = _launch_cmd(tmp_path, bag)
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=220)
    assert r.returncode == 0, r.stdout + r.stderr
    data = load_bag(bag)  # mcap reader + ros2 decoder from the bag's own schemas
    for alg in ("haql", "q"):
        ids, m = steps_matrix(data.episodes, alg)
        assert ids == [0] and m.shape == (1, EPISODES)
        np.testing.assert_array_equal(m[0], _in_process(alg, y, "truth")[0])  # same seed, same episode lengths
    goals = [e for e in data.episodes if e["reached_goal"]]
    assert len(goals) >= 6 and all(e["steps"] < CAP and e["ground_truth_in_goal"] for e in goals)
    assert ("haql", 0) in data.heuristics and ("q", 0, 5) in data.paths
    est_truth = data.paths[("q", 0, 5)]
    np.testing.assert_allclose(est_truth[:, :2], est_truth[:, 3:5])  # the stand-in localizes perfectly


def test_killed_node_stops_the_run_with_a_readable_bag(tmp_path):
    bag = tmp_path / "bags" / "kill.mcap"
    cmd, _ = _launch_cmd(tmp_path, bag, algorithms="q", cap=100000, episodes=3)
    with started(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as proc:
        logs = bag.parent / "kill_logs"
        deadline = time.monotonic() + 120
        victim = None
        while time.monotonic() < deadline and victim is None:
            time.sleep(0.5)
            lrn = logs / "learner_q_0.log"
            part = next(iter(bag.parent.glob(bag.name + ".*.part")), None)  # the recording until it closes
            if lrn.exists() and part is not None and part.stat().st_size > 20000:
                for c in descendants(proc.pid):  # the simulator is a child of the launcher
                    if "simulator" in Path(f"/proc/{c}/cmdline").read_bytes().decode(errors="replace"):
                        victim = c
        assert victim is not None, "simulator never ran"
        out, err = kill_child_and_finish(proc, victim)
    assert proc.returncode == 1, out + err
    lines = [s for s in err.strip().splitlines() if s.startswith("haql-launch: error")]
    assert len(lines) == 1 and ("simulator" in lines[0] or "learner" in lines[0]), err
    from mcap.reader import make_reader

    with open(bag, "rb") as f:
        summary = make_reader(f).get_summary()  # complete file: summary written at close
    assert summary is not None and summary.statistics.message_count > 0


def test_learner_node_resumes_from_its_checkpoint(ros, tmp_path):
    from haql_ros.qos import RELIABLE

    from haql_msgs.msg import EpisodeSummary, LearningStep

    y = write_small_map(tmp_path / "map")
    geo = [f"{k}:={v}" for k, v in GEOMETRY.items()]
    ros.run("haql_sim", "simulator", "--ros-args", "-p", f"map_yaml:={y}", "-p", "seed:=5")
    ros.start([sys.executable, str(HELPER)], name="truth_localization")
    summaries = ros.collect(EpisodeSummary, "episode_summary", RELIABLE)
    ros.collect(LearningStep, "learning_step", RELIABLE)
    ck = tmp_path / "q.npz"

    def learner(*extra):
        args = [
            "--ros-args",
            "-p",
            "algorithm:=q",
            "-p",
            "episodes:=5",
            "-p",
            "max_steps:=400",
            "-p",
            f"checkpoint:={ck}",
            "-p",
            "use_heuristic_node:=false",
            "-p",
            "wait_for_subscribers:=1",
        ]
        for g in geo:
            args += ["-p", g]
        return ros.run("haql_learner", "learner", *args, *extra, name="learner")

    first = learner()
    ros.wait_until(lambda: len(summaries) >= 1 and ck.exists(), "the first episode and its checkpoint", 60)
    first.proc.send_signal(signal.SIGKILL)
    first.wait(10)
    from haql_learner.core.learner import TabularLearner

    saved = len(TabularLearner.load(ck)[1]["episodes"])
    assert saved >= 1 and saved >= len(summaries)  # every reported episode was checkpointed first
    second = learner("-p", "resume:=true")
    ros.wait_until(lambda: {m.episode for m in summaries} >= {1, 2, 3, 4, 5}, "episodes up to 5", 120, watch=[])
    assert second.wait(30) == 0
    episodes = [m.episode for m in summaries]
    assert len(episodes) == len(set(episodes))  # nothing run twice
    assert set(range(saved + 1, 6)) <= set(episodes)  # continued after the checkpoint to the end
    assert "done, steps per episode" in second.log()


def test_heuristic_node_builds_from_the_records_of_the_request_and_answers_queries(ros, tmp_path):
    from haql_ros.service import call_service

    from haql_learner.nodes import conversions as conv
    from haql_learner.core.environment import IdealizedRobot
    from haql_learner.core.heuristic import NO_ACTION, build_robot_heuristic
    from haql_learner.core.learner import TabularLearner
    from haql_learner.core.structure import StructureFromExploration
    from haql_msgs.srv import BuildHeuristic, QueryHeuristic

    space, goal = geometry_from_values(GEOMETRY)
    ck = tmp_path / "haql.npz"
    cfg = LearnerConfig(algorithm="haql", episodes=3, max_steps=300, visit_threshold=1.0)
    run_session(
        IdealizedRobot(np.random.default_rng(0), size=(2.5, 2.5)),
        cfg,
        np.random.default_rng(1),
        space=space,
        goal=goal,
        checkpoint=ck,
    )
    _, _, arrays = TabularLearner.load(ck)
    st = StructureFromExploration(space)
    st.visits, st.moves, st.failures = arrays["visits"], arrays["moves"], arrays["failures"]
    expected = build_robot_heuristic(st, goal, 1.0, 1, connectivity=4, tie_break="order")  # not the defaults
    assert expected.defined_cells > len(expected.goal_cells)  # a non-trivial heuristic to compare
    geo = [a for k, v in GEOMETRY.items() for a in ("-p", f"{k}:={v}")]
    node = ros.run("haql_learner", "heuristic", "--ros-args", *geo)
    build = ros.wait_for_service(BuildHeuristic, "build_heuristic", timeout=60.0, watch=[node])
    records = {k: arrays[k].ravel().tolist() for k in ("visits", "moves", "failures")}
    short = call_service(
        build, BuildHeuristic.Request(visit_threshold=1.0, **{**records, "moves": [1, 2]}), ros.executor, 20.0
    )
    assert not short.success and "moves has 2 values" in short.message  # mis-sized records build nothing
    res = call_service(
        build,
        BuildHeuristic.Request(
            visit_threshold=1.0, connectivity=4, tie_break="order", stamp=conv.stamp_from_ns(123), **records
        ),
        ros.executor,
        20.0,
    )
    assert res.success, res.message
    got = conv.heuristic_from_msg(res.heuristic, space)
    np.testing.assert_array_equal(got.policy, expected.policy)
    np.testing.assert_array_equal(got.sketch, expected.sketch)
    assert conv.stamp_to_ns(res.heuristic.header.stamp) == 123
    query = ros.wait_for_service(QueryHeuristic, "query_heuristic", timeout=60.0, watch=[node])
    defined = [s for s in range(space.n_states) if expected.action(s) != NO_ACTION]
    for s in (defined[0], defined[len(defined) // 2], defined[-1]):
        q = call_service(query, QueryHeuristic.Request(state=s), ros.executor, 20.0)
        assert q.defined and q.action == expected.action(s)
    undefined = next(s for s in range(space.n_states) if expected.action(s) == NO_ACTION)
    assert not call_service(query, QueryHeuristic.Request(state=undefined), ros.executor, 20.0).defined

    neg = ros.run("haql_learner", "heuristic", "--ros-args", "-p", "eta:=-1.0", name="neg_heuristic")
    assert neg.wait(60.0) == 2
    assert "parameter eta: -1.0 outside [0," in neg.log() and "Traceback" not in neg.log()


def test_robot_bench_reports_both_rates_for_the_same_run(tmp_path, capsys):
    from haql_learner.cli.bench import main

    out = tmp_path / "bench.json"
    assert main(["--episodes", "2", "--max-steps", "40", "--particles", "2000", "--out", str(out)]) == 0
    import json

    r = json.loads(out.read_text())
    assert r["same_steps"] and r["graph"]["steps"] == r["in_process"]["steps"]
    assert r["graph"]["actions"] == sum(r["graph"]["steps"]) and r["graph"]["actions_per_s"] > 0
    runs = r["in_process"]["runs_actions_per_s"]  # --repeat 3 (default): the median of three identical runs
    assert len(runs) == 3 and r["in_process"]["actions_per_s"] == runs[1]
    cpu = r["graph"]["cpu_ms_per_action"]  # every node process was sampled and used CPU
    assert set(cpu) == {"simulator", "mcl", "heuristic", "learner", "recorder"} and min(cpu.values()) > 0
    text = capsys.readouterr().out
    assert f"ratio graph / in-process: {r['ratio']:.3f}" in text and "graph CPU per action" in text  # same figure


def test_main_job_records_a_bag_and_writes_the_report(tmp_path):
    """haql-main (the README's main command) end to end, shortened: demo room, 1 episode, 30-step cap."""
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "haql_learner.cli.main_job",
            "--arena",
            "demo",
            "--episodes",
            "1",
            "--max-steps",
            "30",
            "--particles",
            "2000",
            "--run-name",
            "smoke",
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=200,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "haql-main: report" in r.stdout
    assert (tmp_path / "bags" / "smoke.mcap").stat().st_size > 0
    report = (tmp_path / "results" / "smoke" / "report.md").read_text()
    assert "Table III" in report and (tmp_path / "results" / "smoke" / "fig23_learning_curve.png").exists()
