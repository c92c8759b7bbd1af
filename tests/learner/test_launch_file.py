"""The ROS 2 launch file, checked without ``ros2 launch`` (no ``launch`` package in the pip installation).

``launch``/``launch_ros`` are replaced by recording stand-ins; the test then checks what a real
``ros2 launch`` would be asked to start: every node's package/executable resolves the way ``ros2 run``
resolves it, and every parameter it sets is one the node declares (a typo would otherwise be ignored by
rclpy), and the launch shuts down when the learner exits.
"""

import dataclasses
import importlib.util
import sys
import types
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

LAUNCH_FILE = Path(__file__).resolve().parents[2] / "src" / "haql_learner" / "launch" / "robot_experiment.launch.py"


class _Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _stub_launch(monkeypatch):
    names = {
        "launch": ["LaunchDescription"],
        "launch.actions": ["DeclareLaunchArgument", "EmitEvent", "OpaqueFunction", "RegisterEventHandler"],
        "launch.event_handlers": ["OnProcessExit"],
        "launch.events": ["Shutdown"],
        "launch.substitutions": ["LaunchConfiguration"],
        "launch_ros": [],
        "launch_ros.actions": ["Node"],
    }
    for mod, classes in names.items():
        m = types.ModuleType(mod)
        for c in classes:
            setattr(m, c, type(c, (_Recorded,), {}))
        monkeypatch.setitem(sys.modules, mod, m)


def _declared(package: str, executable: str) -> set[str]:
    """Parameter names the node declares (from the registries the nodes declare them from, + use_sim_time)."""
    from haql_ros.params import BUILTIN

    return set(BUILTIN) | _own(package, executable)


def _own(package: str, executable: str) -> set[str]:
    from haql_learner.nodes import heuristic_node, learner_node
    from haql_learner.core.learner import LearnerConfig
    from haql_learner.core.state import GEOMETRY_PARAMETERS
    from haql_localization import mcl_node
    from haql_localization.core import MclConfig
    from haql_ros.robots import HOST_PARAMETERS
    from haql_sim.core import SimConfig

    if (package, executable) == ("haql_learner", "learner"):
        return {f.name for f in dataclasses.fields(LearnerConfig)} | set(learner_node._EXTRA) | set(GEOMETRY_PARAMETERS)
    if (package, executable) == ("haql_learner", "heuristic"):
        return set(heuristic_node._PARAMS) | set(HOST_PARAMETERS) | set(GEOMETRY_PARAMETERS)
    if (package, executable) == ("haql_localization", "mcl"):
        return set(MclConfig.describe()) | set(mcl_node.NODE_PARAMETERS) | set(HOST_PARAMETERS)
    if (package, executable) == ("haql_sim", "simulator"):
        return set(SimConfig.describe()) | set(HOST_PARAMETERS)
    if (package, executable) == ("haql_ros", "recorder"):
        from haql_ros.recorder import recorder_parameters

        return set(recorder_parameters())
    raise AssertionError(f"unexpected node {package}/{executable}")


def _launch(monkeypatch, **overrides):
    """(launch argument names, entities of the session) of the launch file with ``overrides`` given."""
    _stub_launch(monkeypatch)
    spec = importlib.util.spec_from_file_location("robot_experiment_launch", LAUNCH_FILE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    desc = mod.generate_launch_description()
    declared = [e for e in desc.args[0] if type(e).__name__ == "DeclareLaunchArgument"]
    values = {e.args[0]: e.kwargs["default_value"] for e in declared}
    assert set(overrides) <= set(values), "a launch argument the test sets is not declared"
    context = types.SimpleNamespace(launch_configurations={**values, **{k: str(v) for k, v in overrides.items()}})
    opaque = next(e for e in desc.args[0] if type(e).__name__ == "OpaqueFunction")
    return set(values), opaque.kwargs["function"](context)


def test_launch_file_starts_resolvable_nodes_with_declared_parameters(monkeypatch):
    from haql_ros.run import resolve_executable

    args, entities = _launch(monkeypatch)
    nodes = [e for e in entities if type(e).__name__ == "Node"]
    started = {(n.kwargs["package"], n.kwargs["executable"]) for n in nodes}
    assert started == {
        ("haql_sim", "simulator"),
        ("haql_localization", "mcl"),
        ("haql_learner", "heuristic"),
        ("haql_learner", "learner"),
        ("haql_ros", "recorder"),
    }
    for n in nodes:
        pkg, exe = n.kwargs["package"], n.kwargs["executable"]
        assert resolve_executable(pkg, exe).exists()
        params = {k: v for d in n.kwargs.get("parameters", []) for k, v in d.items()}
        unknown = set(params) - _declared(pkg, exe)
        assert not unknown, f"{pkg}/{exe}: parameters not declared by the node: {unknown}"
    handler = next(e for e in entities if type(e).__name__ == "RegisterEventHandler").args[0]
    learner = next(n for n in nodes if n.kwargs["executable"] == "learner")
    assert handler.kwargs["target_action"] is learner
    assert type(handler.kwargs["on_exit"][0].kwargs["event"]).__name__ == "Shutdown"


def test_launch_file_passes_the_seeds_and_particles_haql_launch_passes(monkeypatch):
    from haql_learner.cli.launcher import session_parameters
    from haql_learner.core.session import robot_session_seeds

    _, entities = _launch(monkeypatch, seed=7, session=3, particles=300, algorithm="q")
    params = {n.kwargs["executable"]: n.kwargs["parameters"][0] for n in entities if type(n).__name__ == "Node"}
    _, sim_seed, mcl_seed = robot_session_seeds(7, 3)
    assert params["simulator"]["seed"] == sim_seed and params["mcl"]["seed"] == mcl_seed
    assert params["mcl"]["max_particles"] == 300 and params["mcl"]["min_particles"] == 300  # valid below 500
    assert (params["learner"]["seed"], params["learner"]["session"], params["learner"]["algorithm"]) == (7, 3, "q")
    same = session_parameters("q", 3, 7, {"episodes": 10, "max_steps": 0, "eta": 5.0}, 300, 30.0)
    assert {k: params[k] for k in same} == same  # exactly haql-launch's parameters for this session
    assert all(params[k]["use_sim_time"] for k in ("mcl", "heuristic", "learner"))  # on the simulator's /clock
    assert "use_sim_time" not in params["simulator"]  # the clock source itself
