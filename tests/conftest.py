"""Shared pytest fixtures: isolated ROS domains and node processes (see tests/ros_harness.py).

Every test gets its own ``ROS_DOMAIN_ID`` and localhost-only discovery; node processes are
always torn down, and their logs are printed when the test fails.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
# pytest runs with --import-mode=importlib (test files in different areas may share a basename);
# tests/ (ros_harness, foundation.msggen) and every tests/<area>/ (its helper modules) go on sys.path.
_TESTS = Path(__file__).resolve().parent
for _d in [_TESTS, *sorted(p for p in _TESTS.iterdir() if p.is_dir() and not p.name.startswith((".", "_")))]:
    if str(_d) not in sys.path:
        sys.path.append(str(_d))

REPO_ROOT = Path(__file__).resolve().parent.parent
# The optimum's lattice cache (haql_sim.optimum): one fresh directory per test run, shared by its tests and the
# processes they start (the default arena's lattice is built once, about 10 s).
os.environ.setdefault("HAQL_CACHE_DIR", tempfile.mkdtemp(prefix="haql-test-cache-"))


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_runtest_makereport(item, call):
    """Remember each phase's report on the item so fixtures can tell whether the test failed."""
    outcome = yield
    rep = outcome.get_result()
    setattr(item, "rep_" + rep.when, rep)


@pytest.fixture
def ros_factory(request, tmp_path):
    """Factory of :class:`ros_harness.RosTestEnv` objects (one domain each), all closed at teardown."""
    from ros_harness import RosTestEnv

    envs = []

    def make(name: str = "test_harness") -> RosTestEnv:
        env = RosTestEnv(tmp_path / f"logs{len(envs)}", name=name)
        envs.append(env)
        return env

    yield make
    failed = getattr(request.node, "rep_call", None) is not None and request.node.rep_call.failed
    for env in reversed(envs):
        logs = env.close()
        if failed:
            print(f"\n===== ROS domain {env.domain_id} process logs =====")
            print("\n".join(logs))


@pytest.fixture
def ros(ros_factory):
    """One isolated ROS domain with an in-test node; processes started on it are torn down."""
    return ros_factory()


def pytest_sessionfinish(session, exitstatus):
    """Remove Fast DDS shared-memory segments left by node processes that were killed (SIGKILL tests).

    ``fastdds shm clean`` only removes zombie segments (no live owner), so concurrent runs are safe.
    """
    tool = shutil.which("fastdds")
    if tool:
        subprocess.run(
            [tool, "shm", "clean"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=60, check=False
        )
