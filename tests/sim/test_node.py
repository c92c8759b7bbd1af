"""The simulator node in its own process (started as ``ros2 run haql_sim simulator`` through the project's
harness, tests/ros_harness.py): services answer, topics arrive with the answered stamps, bad input is handled."""

from __future__ import annotations

import math

import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("haql_msgs")

from haql_ros.qos import LATCHED, RELIABLE
from haql_ros.service import call_service
from nav_msgs.msg import OccupancyGrid, Odometry
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from haql_msgs.msg import SonarArray
from haql_msgs.srv import ExecuteAction, ResetRobot

pytestmark = [pytest.mark.ros, pytest.mark.timeout(90)]


def _stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def test_bad_startup_parameter_is_one_line_error(ros):
    proc = ros.run("haql_sim", "simulator", "--ros-args", "-p", "map_yaml:=/nonexistent/arena.yaml")
    assert proc.wait(timeout=30) == 2
    err = proc.log().strip()
    assert "arena.yaml" in err and "not found" in err
    assert "Traceback" not in err and len(err.splitlines()) == 1


def test_unknown_parameter_is_rejected(ros):
    proc = ros.run("haql_sim", "simulator", "--ros-args", "-p", "step_distanse:=0.3")
    assert proc.wait(timeout=30) == 2
    assert "unknown parameter(s): step_distanse" in proc.log()


def test_services_and_topics(ros):
    proc = ros.run(
        "haql_sim",
        "simulator",
        "--ros-args",
        "-p",
        "seed:=3",
        "-p",
        "actuation_distance_std:=0.0",
        "-p",
        "actuation_heading_std:=0.0",
    )
    got = {
        "sonar": ros.collect(SonarArray, "sonar", RELIABLE),
        "odom": ros.collect(Odometry, "odom", RELIABLE),
        "ground_truth": ros.collect(Odometry, "ground_truth", RELIABLE),
        "clock": ros.collect(Clock, "clock", RELIABLE),
        "map": ros.collect(OccupancyGrid, "map", LATCHED),
    }
    act_client = ros.wait_for_service(ExecuteAction, "execute_action", timeout=40.0)
    reset_client = ros.wait_for_service(ResetRobot, "reset")
    for sub in got.values():
        ros.wait_for_publisher_match(sub.subscription)

    def act(code):
        return call_service(act_client, ExecuteAction.Request(action=code), ros.executor, 20.0)

    def reset(request):
        return call_service(reset_client, request, ros.executor, 20.0)

    def wait_stamp(stamp, topics=("sonar", "odom", "ground_truth")):
        ros.wait_until(
            lambda: all(any(_stamp_ns(m.header.stamp) == stamp for m in got[k]) for k in topics),
            f"messages stamped {stamp}",
            timeout=10.0,
        )
        return {k: next(m for m in got[k] if _stamp_ns(m.header.stamp) == stamp) for k in topics}

    req = ResetRobot.Request(random_pose=False)
    req.pose.x, req.pose.y, req.pose.theta = 5.0, 5.0, 0.0
    res = reset(req)
    assert res.success, res.message
    assert (res.pose.x, res.pose.y, res.pose.theta) == pytest.approx((5.0, 5.0, 0.0))
    wait_stamp(_stamp_ns(res.stamp))

    res = act(ExecuteAction.Request.AHEAD)
    assert res.success and not res.bumped and res.step == 1
    stamp = _stamp_ns(res.stamp)
    msgs = wait_stamp(stamp)
    ros.wait_until(
        lambda: any(_stamp_ns(m.clock) == stamp for m in got["clock"]) and len(got["map"]) > 0,
        "clock and map",
        timeout=10.0,
    )
    truth = msgs["ground_truth"]
    assert truth.header.frame_id == "map" and truth.child_frame_id == "base_link"
    assert truth.pose.pose.position.x == pytest.approx(5.5, abs=1e-6)
    assert truth.pose.pose.position.y == pytest.approx(5.0, abs=1e-6)
    sonar = msgs["sonar"]
    assert len(sonar.ranges) == 8 and sonar.max_range == pytest.approx(5.0)
    assert sonar.beam_angles[0] == pytest.approx(math.pi / 2, abs=1e-6)
    from haql_sim.robot import SONAR_MOUNTS

    assert list(sonar.mount_x) == pytest.approx(SONAR_MOUNTS[:, 0], abs=1e-6)
    assert list(sonar.mount_y) == pytest.approx(SONAR_MOUNTS[:, 1], abs=1e-6)
    odom = msgs["odom"]
    assert odom.header.frame_id == "odom" and odom.pose.covariance[0] > 0.0  # grows with the motion
    grid = got["map"][-1]
    assert (grid.info.width, grid.info.height) == (200, 200) and grid.info.resolution == pytest.approx(0.05)
    assert sum(v == 100 for v in grid.data) > 1000 and sum(v == 0 for v in grid.data) > 30000

    # republish: the same stamp and values again, nothing simulated (the next action continues unchanged)
    n_sonar = len(got["sonar"])
    rep = call_service(ros.wait_for_service(Trigger, "republish"), Trigger.Request(), ros.executor, 20.0)
    assert rep.success and str(stamp) in rep.message
    ros.wait_until(lambda: len(got["sonar"]) > n_sonar, "republished sonar", timeout=10.0)
    again = got["sonar"][-1]
    assert _stamp_ns(again.header.stamp) == stamp and list(again.ranges) == list(sonar.ranges)
    nxt = act(ExecuteAction.Request.AHEAD)
    assert nxt.step == 2 and _stamp_ns(nxt.stamp) > stamp
    x2 = wait_stamp(_stamp_ns(nxt.stamp), ("ground_truth",))["ground_truth"].pose.pose.position.x
    assert x2 > 5.6 and (nxt.bumped or x2 == pytest.approx(6.0, abs=1e-6))  # on from x = 5.5

    bad = act(9)
    assert not bad.success and "unknown action" in bad.message
    req.pose.x, req.pose.y = 0.05, 5.0  # inside the outer wall
    bad = reset(req)
    assert not bad.success and "collision" in bad.message
    assert act(2).success  # the node survived the bad requests

    # run-time parameters: action size can change, read-only ones cannot, ranges are enforced
    setp = ros.wait_for_service(SetParameters, "/simulator/set_parameters")

    def set_param(name, value):
        request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        return call_service(setp, request, ros.executor, 10.0).results[0]

    assert set_param("step_distance", 0.25).successful
    assert not set_param("seed", 5).successful
    assert not set_param("step_distance", 9.0).successful
    req.pose.x, req.pose.y, req.pose.theta = 5.0, 5.0, 0.0
    assert reset(req).success
    res = act(ExecuteAction.Request.AHEAD)
    truth = wait_stamp(_stamp_ns(res.stamp), ("ground_truth",))["ground_truth"]
    assert truth.pose.pose.position.x == pytest.approx(5.25, abs=1e-6)
    assert proc.alive()
    assert proc.stop() == 0
