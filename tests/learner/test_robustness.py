"""Issue 17: nothing lost, nothing left running, nothing accepted silently (launcher, haql-main, haql-robot,
haql-analyze, the learner and heuristic nodes)."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("haql_msgs")

from ros_harness import assert_refused, stderr_lines
from procutil import descendants, kill_child_and_finish, kill_parent_and_list_survivors, started
from smallmap import launch_cmd, write_small_map

pytestmark = pytest.mark.timeout(240)

HELPER = Path(__file__).resolve().parent / "helpers" / "truth_localization.py"


def _one_line_error(r, code=2):
    """Exit ``code``, exactly one non-empty stderr line, no traceback."""
    assert r.returncode == code, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr and len(stderr_lines(r.stderr)) == 1, r.stderr
    return stderr_lines(r.stderr)[0]


def _run(*argv, cwd=None, timeout=120):
    return subprocess.run([sys.executable, "-m", *argv], capture_output=True, text=True, timeout=timeout, cwd=cwd)


def _launch_cmd(tmp_path, bag, episodes=3, cap=100000):
    y = write_small_map(tmp_path / "map")
    return launch_cmd(y, bag, "q", episodes, cap, 3, "--executable", f"mcl={HELPER}")


# -- finding 1: recorded data is never destroyed ---------------------------------------------------------------
def test_existing_bag_survives_a_second_launch_and_haql_main_byte_for_byte(tmp_path):
    bag = tmp_path / "bags" / "run.mcap"
    bag.parent.mkdir()
    payload = os.urandom(4096)
    bag.write_bytes(payload)
    r = subprocess.run(_launch_cmd(tmp_path, bag), capture_output=True, text=True, timeout=60)
    assert str(bag) in _one_line_error(r) and "--overwrite" in r.stderr
    r = _run("haql_learner.cli.main_job", "--run-name", "run", "--bags", str(bag.parent), cwd=tmp_path)
    assert str(bag) in _one_line_error(r) and "--overwrite" in r.stderr
    assert bag.read_bytes() == payload
    assert sorted(p.name for p in bag.parent.iterdir()) == ["run.mcap"]  # nothing started, no logs


# -- finding 2: no orphans ------------------------------------------------------------------------------------
def test_kill9_of_the_launcher_leaves_no_node_and_a_readable_bag(tmp_path):
    bag = tmp_path / "bags" / "k9.mcap"
    with started(_launch_cmd(tmp_path, bag), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) as proc:
        nodes: set[int] = set()
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            time.sleep(0.5)
            nodes |= descendants(proc.pid)
            parts = list(bag.parent.glob("k9.mcap.*.part")) if bag.parent.exists() else []
            if len(nodes) >= 5 and parts and parts[0].stat().st_size > 20000:
                break
        else:
            pytest.fail("the graph never recorded")
        nodes |= descendants(proc.pid)
        left = kill_parent_and_list_survivors(proc, nodes, wait=15)
    assert not left, f"{len(left)} of {len(nodes)} node processes outlived the launcher"
    from mcap.reader import make_reader

    with open(bag, "rb") as f:  # the recorder got SIGTERM and closed the bag under its final name
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics.message_count > 0
    assert not list(bag.parent.glob("k9.mcap.*.part"))


def test_launcher_reports_a_killed_recorder_as_a_failure_with_the_recovery_command(tmp_path):
    bag = tmp_path / "bags" / "rec.mcap"
    with started(_launch_cmd(tmp_path, bag), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as proc:
        deadline, victim = time.monotonic() + 120, None
        while time.monotonic() < deadline and victim is None:
            time.sleep(0.5)
            parts = list(bag.parent.glob("rec.mcap.*.part")) if bag.parent.exists() else []
            if parts and parts[0].stat().st_size > 20000:
                victim = int(parts[0].name.split(".")[-2])  # the recorder's pid is in its temporary name
        assert victim is not None, "the recorder never recorded"
        out, err = kill_child_and_finish(proc, victim)
    assert proc.returncode == 1, out + err
    part = bag.parent / f"rec.mcap.{victim}.part"
    assert f"haql-bag-recover {part}" in err and not bag.exists(), err
    assert "haql-launch: bag" not in out  # the bag path is not printed as if it were fine
    r = subprocess.run(["haql-bag-recover", str(part)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and bag.exists(), r.stderr


# -- finding 3: parameters ------------------------------------------------------------------------------------
BAD_LEARNER = [
    ("unknown", ["--ros-args", "-p", "episode:=3"], "episode"),
    ("nan", ["--ros-args", "-p", "eta:=nan"], "eta"),
    ("range", ["--ros-args", "-p", "gamma:=1.0"], "gamma"),
    ("range2", ["--ros-args", "-p", "timeout:=-1.0"], "timeout"),
    ("malformed", ["--ros-args", "-p", "seed"], "--ros-args"),
    ("bogus", ["--ros-args", "--bogus"], "--bogus"),
]
BAD_HEURISTIC = [
    ("unknown", ["--ros-args", "-p", "foo:=1"], "foo"),
    ("nan", ["--ros-args", "-p", "eta:=nan"], "eta"),
    ("range", ["--ros-args", "-p", "visit_threshold:=-1.0"], "visit_threshold"),
    ("malformed", ["--ros-args", "-p", "seed"], "--ros-args"),
]


def _refuse_all(exe: str, cases):
    assert_refused([([exe, *args], needle) for _, args, needle in cases])


def test_learner_node_refuses_bad_parameters_in_one_line(tmp_path):
    _refuse_all("learner", BAD_LEARNER)


def test_heuristic_node_refuses_bad_parameters_in_one_line(tmp_path):
    _refuse_all("heuristic", BAD_HEURISTIC)


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--param", "episode=3"], "episode"),
        (["--eta", "nan"], "eta"),
        (["--param", "gamma=1.0"], "gamma"),
        (["--param", "visit_threshold=-1"], "visit_threshold"),
        (["--geometry", "cells_x=0"], "cells_x"),
        (["--map", "MAPDIR/weird.yaml"], "mode"),
    ],
)
def test_launcher_refuses_bad_values_before_starting_anything(tmp_path, args, needle):
    y = write_small_map(tmp_path / "map")
    (tmp_path / "map" / "weird.yaml").write_text(y.read_text() + "mode: weird\n")
    args = [a.replace("MAPDIR", str(tmp_path / "map")) for a in args]
    bag = tmp_path / "bags" / "x.mcap"
    r = _run("haql_learner.cli.launcher", "--bag", str(bag), *args, timeout=60)
    assert needle in _one_line_error(r)
    assert not bag.parent.exists()


def test_launcher_coerces_an_integer_for_a_float_parameter():
    from haql_learner.cli.launcher import _check_flags, _parser

    _, learner, _, _ = _check_flags(_parser().parse_args(["--param", "alpha=1", "--param", "epsilon=0"]))
    assert learner["alpha"] == 1.0 and isinstance(learner["alpha"], float) and learner["epsilon"] == 0.0


@pytest.mark.parametrize("cmd", ["run", "reproduce"])
@pytest.mark.parametrize(
    "args, needle",
    [
        (["--eta", "nan"], "eta"),
        (["--gamma", "1.0"], "gamma"),
        (["--visit-threshold", "-1"], "visit_threshold"),
        (["--map", "MAPDIR/weird.yaml"], "mode"),
    ],
)
def test_haql_robot_refuses_bad_values_before_any_work(tmp_path, cmd, args, needle):
    y = write_small_map(tmp_path / "map")
    (tmp_path / "map" / "weird.yaml").write_text(y.read_text() + "mode: weird\n")
    args = [a.replace("MAPDIR", str(tmp_path / "map")) for a in args]
    out = tmp_path / "out"
    r = _run("haql_learner.cli.driver", cmd, "--env", "ideal", "--episodes", "2", "--out", str(out), *args)
    assert needle in _one_line_error(r)
    assert not (out / "config.json").exists()


# -- finding 4: resume verifies ------------------------------------------------------------------------------
_REPRODUCE = (
    "reproduce --env ideal --sessions 2 --episodes 5 --acceleration-episode 3 --workers 1 --no-analysis".split()
)


def _reproduce(out: Path, *extra: str, check: bool = True):
    r = _run("haql_learner.cli.driver", *_REPRODUCE, *extra, "--out", str(out))
    if check:
        assert r.returncode == 0, r.stderr
    return r


def _episodes(out: Path) -> dict:
    rows = {}
    for js in sorted((out / "sessions").glob("*.json")):
        eps = json.loads(js.read_text())["episodes"]
        rows[js.name] = [{k: v for k, v in e.items() if k != "wall_seconds"} for e in eps]
        with np.load(js.with_suffix(".npz")) as z:
            rows[js.name + ":visits"] = z["visits"].tolist()
    return rows


def test_truncated_session_files_are_rerun_with_results_equal_to_an_uninterrupted_run(tmp_path):
    whole, resumed = tmp_path / "whole", tmp_path / "resumed"
    _reproduce(whole)
    _reproduce(resumed)
    npz = resumed / "sessions" / "haql_001.npz"
    npz.write_bytes(npz.read_bytes()[:200])  # truncated NPZ
    js = resumed / "sessions" / "q_000.json"
    js.write_text(js.read_text()[:300])  # truncated JSON
    (resumed / "sessions" / "q_001.npz").unlink()  # missing NPZ
    r = _reproduce(resumed)
    assert "3 of 4 sessions" not in r.stdout and "1 of 4 sessions already done" in r.stdout, r.stdout
    for name in ("haql_001.npz", "q_000.json", "q_001.npz"):
        assert name in r.stderr, r.stderr
    assert (resumed / "sessions" / "corrupt" / "haql_001.npz").exists()
    assert _episodes(resumed) == _episodes(whole)


def test_reproduce_names_an_unreadable_config_and_the_settings_that_differ(tmp_path):
    out = tmp_path / "out"
    _reproduce(out)
    r = _reproduce(out, "--eta", "7", check=False)
    line = _one_line_error(r)
    assert "learner.eta" in line and "5.0" in line and "7.0" in line
    cfg = out / "config.json"
    cfg.write_text(cfg.read_text()[:50])
    r = _run("haql_learner.cli.driver", "reproduce", "--env", "ideal", "--out", str(out), "--no-analysis")
    assert str(cfg) in _one_line_error(r)


def test_kill9_of_reproduce_leaves_no_worker(tmp_path):
    out = tmp_path / "out"
    with started(
        [
            sys.executable,
            "-m",
            "haql_learner.cli.driver",
            "reproduce",
            "--env",
            "ideal",
            "--sessions",
            "40",
            "--episodes",
            "30",
            "--workers",
            "2",
            "--no-analysis",
            "--out",
            str(out),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    ) as proc:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not list((out / "sessions").glob("*.json")):
            time.sleep(0.2)
        workers = descendants(proc.pid)
        assert workers, "no worker started"
        left = kill_parent_and_list_survivors(proc, workers, wait=10)
    assert not left
    assert "Traceback" not in proc.stderr.read()


# -- finding 5: file-system faults are one line ---------------------------------------------------------------
def test_output_paths_that_cannot_be_written_give_one_line(tmp_path):
    """A file where a directory must be (root ignores permissions, so not-a-directory stands for them)."""
    blocker = tmp_path / "file"
    blocker.write_text("x")
    out = _reproduce(tmp_path / "res") and tmp_path / "res"
    cases = [
        ("haql_learner.cli.analysis", str(out), "--out", str(blocker / "report")),
        (
            "haql_learner.cli.driver",
            "reproduce",
            "--env",
            "ideal",
            "--sessions",
            "1",
            "--episodes",
            "1",
            "--out",
            str(blocker / "robot"),
        ),
        ("haql_learner.cli.driver", "run", "--env", "ideal", "--episodes", "1", "--out", str(blocker / "run")),
        ("haql_core.cli", "fig61", "--structure-episodes", "1", "--out", str(blocker / "fig")),
        ("haql_learner.cli.launcher", "--bag", str(blocker / "x.mcap")),
    ]
    for argv in cases:
        r = _run(*argv)
        line = _one_line_error(r)
        assert str(blocker) in line and "not a directory" in line, (argv, line)


def test_bad_map_yaml_through_haql_robot_run_is_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("image: nothere.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    r = _run("haql_learner.cli.driver", "run", "--env", "sim", "--episodes", "1", "--map", str(bad))
    assert str(bad) in _one_line_error(r)


# -- finding 6: helpful messages -------------------------------------------------------------------------------
def test_truncated_bag_error_names_haql_bag_recover_and_a_directory_keeps_the_good_bags(tmp_path):
    from bagutil import write_bag

    good = tmp_path / "bags" / "good.mcap"
    good.parent.mkdir()
    poses = [((0.1 * i, 0.1 * i, 0.0), (0.1 * i, 0.1 * i, 0.0)) for i in range(30)]
    write_bag(good, [("q", 0, e, poses, True) for e in range(1, 4)])
    cut = tmp_path / "bags" / "cut.mcap"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    r = _run("haql_learner.cli.analysis", str(cut), "--out", str(tmp_path / "r1"))
    line = _one_line_error(r)
    assert "haql-bag-recover" in line and str(cut) in line
    r = _run("haql_learner.cli.analysis", str(tmp_path / "bags"), "--out", str(tmp_path / "r2"))
    assert r.returncode == 0, r.stderr
    assert "cut.mcap" in r.stderr
    report = (tmp_path / "r2" / "report.md").read_text()
    assert "left out" in report and "cut.mcap" in report
    assert "topic missing: map" in report  # a bag holding only some topics says which are missing


def test_a_foreign_bag_reusing_our_type_name_is_called_foreign_not_truncated(tmp_path):
    from bagutil import write_string_bag

    bag = write_string_bag(tmp_path / "foreign.mcap", "haql_msgs/msg/EpisodeSummary", "/episode_summary")
    line = _one_line_error(_run("haql_learner.cli.analysis", str(bag), "--out", str(tmp_path / "r")))
    assert "foreign" in line and "truncated" not in line
