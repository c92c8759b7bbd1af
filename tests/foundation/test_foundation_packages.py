"""Every package is a real ament package and every declared executable resolves like ``ros2 run``."""

import ast
import os
import subprocess
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory, get_packages_with_prefixes

from haql_ros.run import ResolveError, resolve_executable

REPO = Path(__file__).resolve().parents[2]
PACKAGE_DIRS = sorted(p.parent for p in (REPO / "src").glob("*/package.xml"))


def declared_console_scripts(setup_py: Path):
    """``name`` of every ``console_scripts`` entry in a setup.py (read from its source)."""
    tree = ast.parse(setup_py.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == "entry_points":
            entry_points = ast.literal_eval(node.value)
            return [e.split("=")[0].strip() for e in entry_points.get("console_scripts", []) if e.strip()]
    return []


def _pkg_name(pkg_dir: Path) -> str:
    text = (pkg_dir / "package.xml").read_text()
    return text.split("<name>")[1].split("</name>")[0].strip()


@pytest.mark.parametrize("pkg_dir", PACKAGE_DIRS, ids=lambda p: p.name)
def test_package_is_in_the_ament_index(pkg_dir):
    name = _pkg_name(pkg_dir)
    assert name in get_packages_with_prefixes()
    assert (Path(get_package_share_directory(name)) / "package.xml").is_file()


@pytest.mark.parametrize("pkg_dir", [p for p in PACKAGE_DIRS if (p / "setup.py").is_file()], ids=lambda p: p.name)
def test_every_declared_executable_resolves_like_ros2_run(pkg_dir):
    name = _pkg_name(pkg_dir)
    assert "install_scripts=$base/lib/" + name in (pkg_dir / "setup.cfg").read_text()
    for exe in declared_console_scripts(pkg_dir / "setup.py"):
        path = resolve_executable(name, exe)
        assert path == Path(get_package_prefix(name)) / "lib" / name / exe
        assert path.is_file() and os.access(path, os.X_OK)


def test_haql_ros_declares_its_tools():
    assert {"recorder", "haql-ros2-run", "haql-bag-recover"} <= set(
        declared_console_scripts(REPO / "src" / "haql_ros" / "setup.py")
    )


def test_wrong_names_give_one_line_errors_with_the_list():
    with pytest.raises(ResolveError, match="available: .*recorder"):
        resolve_executable("haql_ros", "recordr")
    res = subprocess.run(["haql-ros2-run", "haql_ros", "recordr"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 2
    assert res.stderr.strip().count("\n") == 0
    assert "no executable 'recordr'" in res.stderr and "haql-bag-recover, haql-ros2-run, live, recorder" in res.stderr
    res = subprocess.run(["haql-ros2-run", "no_such_pkg", "x"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "package 'no_such_pkg' not found" in res.stderr


def test_arguments_pass_through_unchanged():
    res = subprocess.run(
        ["haql-ros2-run", "haql_ros", "haql-bag-recover", "--help"], capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 0 and "usage: haql-bag-recover" in res.stdout
