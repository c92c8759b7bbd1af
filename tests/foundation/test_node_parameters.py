"""Issue 13: every node declares its parameters through ``haql_ros.params.declare_config`` (rclpy's public API):
an unknown name (``-p`` or a params file) is refused at start-up with exit 2 and one line; the declared
descriptors carry the description and range; run-time ``SetParameters`` are checked against the same ranges."""

import pytest

pytest.importorskip("rclpy")

from ros_harness import assert_refused

NODES = [
    ("simulator", []),
    ("mcl", []),
    ("heuristic", []),
    ("learner", []),
    ("recorder", []),
    ("scene", []),
    ("live", []),
]


def test_every_node_refuses_an_unknown_parameter_in_one_line(ros, tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text("/**:\n  ros__parameters:\n    no_such_parameter: 3\n")
    out = f"output:={tmp_path / 'x.mcap'}"
    cases = []
    for exe, _ in NODES:
        extra = ["-p", out] if exe == "recorder" else []
        cases.append(([exe, "--ros-args", *extra, "-p", "bogus_name:=1"], "bogus_name"))
        cases.append(([exe, "--ros-args", *extra, "--params-file", str(params)], "no_such_parameter"))
    assert_refused(cases, env=ros.env, timeout=120)
    assert not list(tmp_path.glob("x.mcap*"))


def _node(ros, *overrides):
    from haql_ros.params import ConfigNode

    args = ["--ros-args", *[x for o in overrides for x in ("-p", o)]]
    return ConfigNode("params_probe", context=ros.context, cli_args=args, use_global_arguments=False)


def test_declare_config_takes_a_dataclass_describes_and_checks_set_parameters(ros):
    from haql_ros.node_main import UsageError
    from haql_ros.params import declare_config
    from haql_sim.core import SimConfig
    from rclpy.parameter import Parameter

    node = _node(ros, "step_distance:=1", "use_sim_time:=true")
    try:
        values = declare_config(node, SimConfig)
        assert values["step_distance"] == 1.0 and isinstance(values["step_distance"], float)
        assert node.get_parameter("step_distance").value == 1.0
        assert node.get_parameter("use_sim_time").value is True  # rclpy's own parameter is left alone
        d = node.describe_parameter("step_distance")
        assert "AHEAD/BACK distance" in d.description and not d.read_only
        assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (0.01, 2.0)
        assert node.describe_parameter("seed").read_only and node.describe_parameter("seed").integer_range
        assert not node.set_parameters([Parameter("step_distance", value=5.0)])[0].successful
        assert not node.set_parameters([Parameter("sonar_noise_std", value=float("nan"))])[0].successful
        assert node.set_parameters([Parameter("step_distance", value=0.25)])[0].successful
    finally:
        node.destroy_node()
    node = _node(ros, "bogus:=1")
    try:
        with pytest.raises(UsageError, match="unknown parameter.*bogus"):
            declare_config(node, SimConfig)
    finally:
        node.destroy_node()
    with pytest.raises(UsageError, match="parameter"):
        _node(ros, "topics:=[]")  # a value without a type: one line, not an rclpy traceback


def test_declare_config_refuses_a_plain_node(ros):
    from haql_ros.params import declare_config
    from haql_sim.core import SimConfig

    with pytest.raises(TypeError, match="ConfigNode"):
        declare_config(ros.node, SimConfig)
