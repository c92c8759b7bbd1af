"""One formatter for the whole tree: ``ruff format`` (settings in pyproject.toml) leaves every file as it is."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_tree_is_ruff_formatted():
    r = subprocess.run(
        [sys.executable, "-m", "ruff", "format", "--check", "src", "tests", "scripts"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, f"run `./haql exec ruff format src tests scripts`:\n{r.stdout}{r.stderr}"


def test_the_tree_passes_ruff_check():
    r = subprocess.run(
        [sys.executable, "-m", "ruff", "check", "--output-format", "concise", "src", "tests", "scripts"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stdout + r.stderr
