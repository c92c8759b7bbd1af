"""Smoke tests of the console commands (tiny budgets, run as subprocesses)."""

from __future__ import annotations

import json
import subprocess
import sys


def _run(args, stdin=""):
    return subprocess.run(
        [sys.executable, "-m", *args], input=stdin, capture_output=True, text=True, timeout=120, check=False
    )


def test_bench_prints_one_json_line_per_configuration():
    out = _run(["haql_sim.bench", "--actions", "200", "--dynamic-actions", "3", "--json"])
    assert out.returncode == 0, out.stderr
    rows = [json.loads(line) for line in out.stdout.splitlines()]
    assert [(r["backend"], r["query_engine"]) for r in rows] == [
        ("kinematic", "boxes"),
        ("kinematic", "pybullet"),
        ("dynamic", "boxes"),
    ]
    assert all(r["actions_per_s"] > 0 and r["real_time_factor"] > 0 for r in rows)
    bad = _run(["haql_sim.bench", "--actions", "0"])
    assert bad.returncode == 2 and "error" in bad.stderr and "Traceback" not in bad.stderr


def test_teleop_drives_the_core_from_stdin():
    out = _run(["haql_sim.teleop", "--seed", "4"], stdin="w\na\nd\ns\nhelp\nq\n")
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert len([ln for ln in lines if ln.startswith("t=")]) == 5 and any("keys:" in ln for ln in lines)
    bad = _run(["haql_sim.teleop", "--map", "/nonexistent.yaml"], stdin="q\n")
    assert bad.returncode == 2 and "nonexistent.yaml" in bad.stderr and "Traceback" not in bad.stderr
