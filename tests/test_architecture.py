"""The import structure the README's "Architecture" section describes, read from the sources (no import runs).

* no import cycle between modules, function-local imports included;
* no module imports a command module (a console-script target: ``haql-*`` commands and the nodes' ``main``),
  except another command module;
* packages import only the packages below them, and declare each one they import in package.xml;
* the ROS-free cores (haql_core, the ``core`` modules of the robot packages) never import rclpy or a node.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

SRC = Path(__file__).resolve().parents[1] / "src"
OURS = ("haql_core", "haql_ros", "haql_sim", "haql_localization", "haql_learner")
LAYERS = {  # package -> our packages it may import (haql_msgs is an interface package, allowed for ROS layers)
    "haql_core": set(),
    "haql_ros": {"haql_core"},
    "haql_sim": {"haql_core", "haql_ros"},
    "haql_localization": {"haql_core", "haql_ros", "haql_sim"},
    "haql_learner": {"haql_core", "haql_ros", "haql_sim", "haql_localization"},
}
ROS_FREE = [
    r"haql_core\..*",
    r"haql_learner\.core\..*",
    r"haql_sim\.(core|world|kernels|robot|arena|optimum|odometry|dynamic)",
    r"haql_localization\.(core|kernels)",
    r"haql_ros\.(domain|msgdefs|mcap_writer|run|bag_recover)",
]


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in OURS:
        root = SRC / pkg / pkg
        for f in root.rglob("*.py"):
            parts = f.relative_to(SRC / pkg).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = f
    return out


def _imports(name: str, path: Path, modules: dict) -> set[str]:
    """Our modules that ``name`` imports anywhere in its body (top level or inside functions)."""
    is_pkg = path.name == "__init__.py"
    base = name.split(".") if is_pkg else name.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            if node.level:
                mod = ".".join(base[: len(base) - node.level + 1] + ([mod] if mod else []))
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in modules else mod for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in modules:  # `import haql_sim.core.x` -> the longest module prefix we have
                t = t.rpartition(".")[0]
            if t and t != name:
                found.add(t)
    return found


def _graph():
    modules = _modules()
    return modules, {m: _imports(m, p, modules) for m, p in modules.items()}


def _commands() -> set[str]:
    """Console-script targets of every setup.py, and the ``python -m <pkg>`` modules."""
    targets = {f"{pkg}.__main__" for pkg in OURS if (SRC / pkg / pkg / "__main__.py").exists()}
    for setup in SRC.glob("*/setup.py"):
        targets |= set(re.findall(r'=\s*([a-z_.]+):[a-z_]+"', setup.read_text()))
    return targets


def test_no_import_cycle_anywhere():
    modules, edges = _graph()
    names = sorted(modules)
    index = {m: i for i, m in enumerate(names)}
    rows = [index[a] for a in names for b in edges[a]]
    cols = [index[b] for a in names for b in edges[a]]
    g = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(names), len(names)))
    n, labels = connected_components(g, directed=True, connection="strong")
    cycles = [sorted(names[i] for i in np.flatnonzero(labels == c)) for c in range(n)]
    # a package's __init__ importing its own submodules is not a cycle of concern, but none of ours does so
    assert [c for c in cycles if len(c) > 1] == []


def test_only_commands_import_commands():
    _, edges = _graph()
    commands = _commands()
    assert "haql_learner.cli.driver" in commands and "haql_core.cli" in commands  # the scan sees the entry points
    bad = sorted((a, b) for a, bs in edges.items() for b in bs if b in commands and a not in commands)
    assert bad == []


def test_packages_import_only_lower_packages_and_declare_them():
    _, edges = _graph()
    for a, bs in edges.items():
        pa = a.split(".")[0]
        for b in bs:
            pb = b.split(".")[0]
            assert pb == pa or pb in LAYERS[pa], f"{a} imports {b}: {pa} may import only {sorted(LAYERS[pa])}"
    for pkg in OURS:
        xml = (SRC / pkg / "package.xml").read_text()
        declared = set(re.findall(r"<(?:exec_|build_)?depend>([a-z_0-9]+)</", xml))
        used = {b.split(".")[0] for a, bs in edges.items() if a.split(".")[0] == pkg for b in bs} - {pkg}
        assert used <= declared, f"{pkg}/package.xml does not declare {sorted(used - declared)}"


def test_ros_free_cores_import_no_node_and_no_rclpy():
    modules, edges = _graph()
    core = [m for m in modules if any(re.fullmatch(p, m) for p in ROS_FREE)]
    assert "haql_learner.core.session" in core and "haql_sim.core" in core
    for m in core:
        text = modules[m].read_text()
        assert not re.search(r"^\s*(from|import) (rclpy|haql_msgs)\b", text, re.M), m
        assert all(any(re.fullmatch(p, b) for p in ROS_FREE) for b in edges[m]), (m, edges[m])
