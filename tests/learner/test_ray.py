"""Issue 16: the Ray backend gives the local backend's numbers; sweeps on Ray Tune resume and name failures.

One local Ray instance for the module (2 CPUs, no dashboard); the cluster test starts its own
``ray start --head`` on free ports in a process group of its own and kills that group at the end.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from haql_core.backend import TaskFailure, ray_imap
from haql_core.experiments import reproduce_cli
from haql_learner.cli import driver, sweep

GRID = ["6.2.2", "--sessions", "2", "--episodes", "20", "--no-progress"]
ROBOT = ["reproduce", "--env", "ideal", "--sessions", "2", "--episodes", "6", "--max-steps", "300", "--no-analysis"]


@pytest.fixture(scope="module")
def ray_local():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, logging_level="WARNING", log_to_driver=False)
    yield ray
    ray.shutdown()


def _grid_arrays(out: Path) -> dict:
    got = {}
    for p in sorted(out.glob("*/sessions/*/*.npz")):
        with np.load(p) as z:
            got[str(p.relative_to(out))] = {k: z[k].copy() for k in ("steps", "truncated", "heuristic_policy", "key")}
    assert got, f"no sessions under {out}"
    return got


def _assert_grid_equal(a: Path, b: Path) -> None:
    ga, gb = _grid_arrays(a), _grid_arrays(b)
    assert ga.keys() == gb.keys()
    for k in ga:
        for name in ga[k]:
            assert np.array_equal(ga[k][name], gb[k][name]), (k, name)


def _robot_sessions(out: Path) -> dict:
    got = {}
    for js in sorted((out / "sessions").glob("*.json")):
        doc = json.loads(js.read_text())
        doc["meta"].pop("wall_seconds")
        for e in doc["episodes"]:
            e.pop("wall_seconds")
        got[js.name] = (doc, js.with_suffix(".npz").read_bytes())
    assert got, f"no sessions under {out}"
    return got


def test_grid_reproduce_on_ray_equals_local(ray_local, tmp_path):
    assert reproduce_cli.main([*GRID, "--workers", "1", "--out", str(tmp_path / "local")]) == 0
    assert reproduce_cli.main([*GRID, "--backend", "ray", "--out", str(tmp_path / "ray")]) == 0
    _assert_grid_equal(tmp_path / "local", tmp_path / "ray")
    runs = [json.loads(x) for x in (tmp_path / "ray" / "runs.jsonl").read_text().splitlines()]
    assert runs[-1]["backend"] == "ray" and runs[-1]["ran"] == 4


def test_robot_reproduce_on_ray_equals_local(ray_local, tmp_path):
    assert driver.main([*ROBOT, "--workers", "1", "--out", str(tmp_path / "local")]) == 0
    assert driver.main([*ROBOT, "--backend", "ray", "--out", str(tmp_path / "ray")]) == 0
    a, b = _robot_sessions(tmp_path / "local"), _robot_sessions(tmp_path / "ray")
    assert a.keys() == b.keys() and len(a) == 4
    for k in a:
        assert a[k][0] == b[k][0], k  # every episode record and the settings
        assert a[k][1] == b[k][1], k  # the NPZ (visits, heuristic, paths) byte for byte


def test_crashed_worker_and_raising_task_are_named(ray_local):
    def work(x):
        if x == 1:
            os._exit(3)  # the worker process dies
        if x == 2:
            raise ValueError("bad combination")
        return x * 10

    got = dict(ray_imap(work, [0, 1, 2, 3], name=lambda x: f"task {x}", max_retries=0))
    assert got[0] == 0 and got[3] == 30
    assert isinstance(got[1], TaskFailure) and got[1].name == "task 1"
    assert isinstance(got[2], TaskFailure) and got[2].name == "task 2" and "bad combination" in got[2].error


def test_local_backend_does_not_import_ray(tmp_path):
    code = (
        "import sys; from haql_core.experiments import reproduce_cli; "
        f"rc = reproduce_cli.main({[*GRID, '--workers', '1', '--out', str(tmp_path)]!r}); "
        "assert rc == 0, rc; assert 'ray' not in sys.modules, 'ray imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_ray_backend_arguments_checked(capsys, tmp_path):
    assert driver.main([*ROBOT, "--ray-address", "auto", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["haql-robot: error: --ray-address needs --backend ray"]


def test_robot_sweep_branches_equal_whole_sessions_and_failures_are_rows(ray_local, tmp_path):
    # eta = 5 (the default) branched from the shared episode-4 checkpoints must equal reproduce's HAQL sessions
    assert driver.main([*ROBOT, "--workers", "1", "--out", str(tmp_path / "ref")]) == 0
    out = tmp_path / "sweep"
    base = [
        "robot",
        "--env",
        "ideal",
        "--sessions",
        "2",
        "--episodes",
        "6",
        "--max-steps",
        "300",
        "--no-progress",
        "--out",
        str(out),
    ]
    assert sweep.main([*base, "--param", "eta=1,5"]) == 0
    ref = _robot_sessions(tmp_path / "ref")
    for k in ("haql_000.json", "haql_001.json", "q_000.json", "q_001.json"):
        doc = json.loads((out / "points" / "eta=5" / "sessions" / k).read_text())
        assert [e["steps"] for e in doc["episodes"]] == [e["steps"] for e in ref[k][0]["episodes"]], k
    import pandas as pd

    table = pd.read_csv(out / "sweep.csv")
    assert len(table) == 2 * 2 * 2 * 6 and set(table["status"]) == {"ok"}
    assert (out / "fig_eta.png").stat().st_size > 0
    summary = pd.read_csv(out / "summary.csv")
    assert set(summary["episodes"]) == {"5-6"}


def test_grid_sweep_invalid_combination_is_a_named_failure(ray_local, tmp_path, capsys):
    out = tmp_path / "g"
    argv = [
        "grid",
        "6.2.3",
        "--sessions",
        "2",
        "--episodes",
        "12",
        "--variants",
        "none",
        "--no-progress",
        "--out",
        str(out),
        "--param",
        "move_episode=6,12",
    ]
    assert sweep.main(argv) == 1  # move_episode=12 needs more than 12 episodes
    import pandas as pd

    table = pd.read_csv(out / "sweep.csv")
    bad = table[table["status"] == "error"]
    assert sorted(bad["session"]) == [0, 1] and set(bad["point"]) == {"move_episode=12"}
    assert bad["error"].str.contains("heuristic is built after episode 12").all()
    assert set(table[table["status"] == "ok"]["point"]) == {"move_episode=6"}
    err = capsys.readouterr().err
    assert "trial move_episode=12 session 0 failed" in err and "trial move_episode=12 session 1 failed" in err


@pytest.mark.parametrize(
    "param,message",
    [
        ("etaa=1,2", "haql-sweep: error: --param etaa: unknown parameter; choose from "),
        ("eta=1,x", "haql-sweep: error: --param eta: 'x' is not a number"),
        ("heuristic_connectivity=6", "haql-sweep: error: --param heuristic_connectivity: '6' is not one of 4, 8"),
        ("eta", "haql-sweep: error: --param 'eta': expected NAME=V1,V2,... (e.g. eta=1,2,5)"),
    ],
)
def test_bad_sweep_parameter_is_one_line_exit_2(param, message, tmp_path, capsys):
    assert sweep.main(["robot", "--env", "ideal", "--param", param, "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(message), err
    assert not (tmp_path / "s").exists()  # refused before anything is written


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _kill_group(proc: subprocess.Popen) -> None:
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=15)
            time.sleep(1.0)  # the group's other members (raylet, gcs) exit after the head's signal
        except subprocess.TimeoutExpired:
            continue


def test_reproduce_through_ray_address_of_a_started_cluster(tmp_path):
    ray_bin = Path(sys.executable).with_name("ray")
    if not ray_bin.exists():
        pytest.skip("ray CLI not installed")
    port = _free_port()
    temp = Path(f"/tmp/haql-ray-{os.getpid()}")  # Ray's socket paths must stay short
    head = subprocess.Popen(
        [
            str(ray_bin),
            "start",
            "--head",
            "--block",
            f"--port={port}",
            "--num-cpus=1",
            "--include-dashboard=false",
            f"--temp-dir={temp}",
            "--disable-usage-stats",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    try:
        deadline = time.time() + 90
        while time.time() < deadline:
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            assert head.poll() is None, head.stdout.read().decode()[-2000:]
            time.sleep(0.5)
        else:
            pytest.fail("ray start --head did not open its port in 90 s")
        local = tmp_path / "local"
        assert reproduce_cli.main([*GRID, "--workers", "1", "--out", str(local)]) == 0
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "haql_core.experiments.reproduce_cli",
                *GRID,
                "--backend",
                "ray",
                "--ray-address",
                f"127.0.0.1:{port}",
                "--out",
                str(tmp_path / "cluster"),
            ],
            capture_output=True,
            text=True,
            timeout=240,
        )
        assert r.returncode == 0, r.stderr[-3000:]
        _assert_grid_equal(local, tmp_path / "cluster")
        runs = [json.loads(x) for x in (tmp_path / "cluster" / "runs.jsonl").read_text().splitlines()]
        assert runs[-1]["ray_cpus"] == 1 and runs[-1]["ray_address"].endswith(str(port))
    finally:
        _kill_group(head)
        shutil.rmtree(temp, ignore_errors=True)


def test_interrupted_sweep_resumes_without_redoing_finished_trials(tmp_path):
    out = tmp_path / "s"
    argv = [
        sys.executable,
        "-m",
        "haql_learner.cli.sweep",
        "robot",
        "--env",
        "ideal",
        "--sessions",
        "4",
        "--episodes",
        "6",
        "--max-steps",
        "400",
        "--workers",
        "1",
        "--no-progress",
        "--out",
        str(out),
        "--param",
        "eta=2,5",
    ]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    done = []
    try:
        deadline = time.time() + 180
        while time.time() < deadline and proc.poll() is None:
            done = sorted(out.glob("points/*/sessions/haql_*.json"))
            if len(done) >= 2:
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the sweep finished before it could be interrupted:\n" + proc.stdout.read()
        before = {p: p.stat().st_mtime_ns for p in out.glob("points/*/sessions/haql_*.json")}
        proc.send_signal(signal.SIGINT)
        first = proc.communicate(timeout=120)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode != 0, first
    r = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    line = [x for x in r.stdout.splitlines() if "trials done" in x][-1]
    now = int(line.split("unfinished; ")[1].split(" trials run now")[0])
    assert 0 < now < 8, line
    for p, t in before.items():  # sessions finished before the interrupt were not run again
        assert p.stat().st_mtime_ns == t, p
    import pandas as pd

    table = pd.read_csv(out / "sweep.csv")
    assert len(table) == 2 * 4 * 2 * 6 and set(table["status"]) == {"ok"}
