"""haql_core imports no ROS: every core module loads with rclpy made unimportable (STYLE.md, convention 1)."""

import os
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[2] / "src" / "haql_core"
MODULES = [
    "gridworld",
    "session",
    "agents",
    "kernels",
    "rng",
    "heuristic",
    "structure",
    "dp",
    "env",
    "plotting",
    "cli",
    "bench",
    "fig61",
    "robot",
]


def test_core_imports_without_rclpy():
    code = "import sys; sys.modules['rclpy'] = None\n" + "".join(f"import haql_core.{m}\n" for m in MODULES)
    code += "assert not any(k.startswith('rclpy') and sys.modules[k] is not None for k in sys.modules)\n"
    env = dict(
        os.environ,
        PYTHONPATH=os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")]),
    )
    r = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
    )
    assert r.returncode == 0, r.stderr
