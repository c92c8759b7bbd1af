"""Issue 17: the simulator node refuses bad parameters (unknown, NaN, out of range, malformed --ros-args, a map
yaml with an unknown mode) with exit 2 and one line."""

import pytest

pytest.importorskip("rclpy")

from ros_harness import assert_refused


def test_simulator_refuses_bad_parameters_in_one_line(ros, tmp_path):
    weird = tmp_path / "weird.yaml"
    weird.write_text("image: x.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nmode: weird\n")
    assert_refused(
        [
            (["simulator", "--ros-args", "-p", "foo:=1"], "foo"),
            (["simulator", "--ros-args", "-p", "step_distance:=nan"], "step_distance"),
            (["simulator", "--ros-args", "-p", "sonar_noise_std:=5.0"], "sonar_noise_std"),
            (["simulator", "--ros-args", "-p", "seed"], "--ros-args"),
            (["simulator", "--ros-args", "-p", f"map_yaml:={weird}"], "mode"),
        ],
        env=ros.env,
    )


def test_simulator_coerces_an_integer_for_a_float_parameter(ros):
    sim = ros.run("haql_sim", "simulator", "--ros-args", "-p", "step_distance:=1")
    from haql_msgs.srv import ExecuteAction

    ros.wait_for_service(ExecuteAction, "execute_action", watch=[sim])
    assert sim.alive()
