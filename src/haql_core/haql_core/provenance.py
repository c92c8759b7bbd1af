"""Provenance of a run, stored with its results: the source commit and the versions of the packages it used."""

from __future__ import annotations

import importlib.metadata as md
import platform
import subprocess
from pathlib import Path

__all__ = ["git_commit", "versions"]

DEFAULT_PACKAGES = ("numpy", "numba", "scipy", "matplotlib", "tqdm", "pybullet", "haql_core")


def git_commit(where: Path | None = None) -> str:
    """``git rev-parse HEAD`` of the tree holding ``where`` (this package), ``-dirty`` when tracked files changed.

    ``"unknown"`` outside a git checkout (e.g. an installed copy).
    """
    cwd = Path(where or __file__).resolve()
    cwd = cwd if cwd.is_dir() else cwd.parent
    try:
        r = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True, text=True, check=False, timeout=10
        )
        if r.returncode == 0:
            dirty = subprocess.run(
                ["git", "status", "--porcelain", "--untracked-files=no"],
                cwd=cwd,
                capture_output=True,
                text=True,
                timeout=10,
                check=False,
            ).stdout.strip()
            return r.stdout.strip() + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return "unknown"


def versions(packages: tuple[str, ...] = DEFAULT_PACKAGES) -> dict[str, str]:
    """Python's version and each installed distribution's (``"missing"`` when absent)."""
    out = {"python": platform.python_version(), "machine": platform.machine()}
    for pkg in packages:
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = "missing"
    return out
