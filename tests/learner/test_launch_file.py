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
    names = {"launch": ["LaunchDescription"],
             "launch.actions": ["DeclareLaunchArgument", "EmitEvent", "RegisterEventHandler"],
             "launch.event_handlers": ["OnProcessExit"], "launch.events": ["Shutdown"],
             "launch.substitutions": ["LaunchConfiguration"], "launch_ros": [], "launch_ros.actions": ["Node"]}
    for mod, classes in names.items():
        m = types.ModuleType(mod)
        for c in classes:
            setattr(m, c, type(c, (_Recorded,), {}))
        monkeypatch.setitem(sys.modules, mod, m)


def _declared(package: str, executable: str) -> set[str]:
    """Parameter names the node declares (from the registries the nodes declare them from)."""
    from haql_learner.nodes import heuristic_node, learner_node
    from haql_learner.core.learner import LearnerConfig
    from haql_learner.core.state import GEOMETRY_PARAMETERS
    from haql_localization import mcl_node
    from haql_localization.core import MclConfig
    from haql_sim.core import SimConfig

    if (package, executable) == ("haql_learner", "learner"):
        return {f.name for f in dataclasses.fields(LearnerConfig)} | set(learner_node._EXTRA) | set(GEOMETRY_PARAMETERS)
    if (package, executable) == ("haql_learner", "heuristic"):
        return set(heuristic_node._PARAMS) | set(GEOMETRY_PARAMETERS)
    if (package, executable) == ("haql_localization", "mcl"):
        return set(MclConfig.describe()) | set(mcl_node.NODE_PARAMETERS)
    if (package, executable) == ("haql_sim", "simulator"):
        return set(SimConfig.describe())
    if (package, executable) == ("haql_ros", "recorder"):
        from haql_ros.recorder import recorder_parameters

        return set(recorder_parameters())
    raise AssertionError(f"unexpected node {package}/{executable}")


def test_launch_file_starts_resolvable_nodes_with_declared_parameters(monkeypatch):
    from haql_ros.run import resolve_executable

    _stub_launch(monkeypatch)
    spec = importlib.util.spec_from_file_location("robot_experiment_launch", LAUNCH_FILE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    desc = mod.generate_launch_description()
    entities = desc.args[0]
    nodes = [e for e in entities if type(e).__name__ == "Node"]
    args = {e.args[0] for e in entities if type(e).__name__ == "DeclareLaunchArgument"}
    started = {(n.kwargs["package"], n.kwargs["executable"]) for n in nodes}
    assert started == {("haql_sim", "simulator"), ("haql_localization", "mcl"), ("haql_learner", "heuristic"),
                       ("haql_learner", "learner"), ("haql_ros", "recorder")}
    for n in nodes:
        pkg, exe = n.kwargs["package"], n.kwargs["executable"]
        assert resolve_executable(pkg, exe).exists()
        params = {k: v for d in n.kwargs.get("parameters", []) for k, v in d.items()}
        unknown = set(params) - _declared(pkg, exe)
        assert not unknown, f"{pkg}/{exe}: parameters not declared by the node: {unknown}"
        for v in params.values():  # every substitution names a declared launch argument
            if type(v).__name__ == "LaunchConfiguration":
                assert v.args[0] in args
    handler = next(e for e in entities if type(e).__name__ == "RegisterEventHandler").args[0]
    learner = next(n for n in nodes if n.kwargs["executable"] == "learner")
    assert handler.kwargs["target_action"] is learner
    assert type(handler.kwargs["on_exit"][0].kwargs["event"]).__name__ == "Shutdown"
