"""Issue 17: the mcl node refuses bad parameters and maps with exit 2 and one line."""

import numpy as np
import pytest
from PIL import Image

pytest.importorskip("rclpy")

from ros_harness import assert_refused


def _map(directory, size_px: int, name: str, extra: str = ""):
    img = np.full((size_px, size_px), 254, dtype=np.uint8)
    img[:2, :] = img[-2:, :] = 0
    img[:, :2] = img[:, -2:] = 0
    Image.fromarray(img).save(directory / f"{name}.pgm")
    y = directory / f"{name}.yaml"
    y.write_text(f"image: {name}.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\n{extra}")
    return y


def test_mcl_refuses_bad_parameters_and_maps_in_one_line(ros, tmp_path):
    good = _map(tmp_path, 50, "good")  # 2.5 m box
    tiny = _map(tmp_path, 8, "tiny")  # 0.4 m box: the robot fits nowhere
    weird = _map(tmp_path, 50, "weird", "mode: weird\n")
    m = f"map_yaml:={good}"
    assert_refused(
        [
            (["mcl", "--ros-args", "-p", m, "-p", "foo:=1"], "foo"),
            (["mcl", "--ros-args", "-p", m, "-p", "sigma_hit:=nan"], "sigma_hit"),
            (["mcl", "--ros-args", "-p", m, "-p", "z_hit:=5.0"], "z_hit"),
            (["mcl", "--ros-args", "-p", m, "-p", "particle_cloud_every:=-1"], "particle_cloud_every"),
            (["mcl", "--ros-args", "-p", m, "-p", "initial_pose:=[50.0, 1.0, 0.0]"], "initial_pose"),
            (["mcl", "--ros-args", "-p", f"map_yaml:={tiny}"], "fits nowhere"),
            (["mcl", "--ros-args", "-p", f"map_yaml:={weird}"], "mode"),
            (["mcl", "--ros-args", "-p", "seed"], "--ros-args"),
        ],
        env=ros.env,
    )
