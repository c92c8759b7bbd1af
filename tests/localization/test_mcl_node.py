"""The mcl node in its own process (``ros2 run haql_localization mcl`` through tests/ros_harness.py), fed by the
simulator node: one mcl_pose per action with the answered stamp, matching ground truth; services; bad input."""

from __future__ import annotations

import math

import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("haql_msgs")

from geometry_msgs.msg import PoseArray, PoseWithCovarianceStamped
from haql_ros.qos import RELIABLE, SENSOR
from haql_ros.service import call_service
from ros_harness import HarnessError
from nav_msgs.msg import Odometry
from std_srvs.srv import Empty

from haql_msgs.msg import SonarArray
from haql_msgs.srv import ExecuteAction, ResetRobot, SetInitialPose

pytestmark = [pytest.mark.ros, pytest.mark.timeout(240)]  # first run after a build compiles the numba kernels


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def test_bad_parameters_are_one_line_errors(ros):
    bad = ros.run("haql_localization", "mcl", "--ros-args", "-p", "map_yaml:=/nonexistent/map.yaml")
    assert bad.wait(60.0) == 2
    assert "map.yaml" in bad.log() and "Traceback" not in bad.log()
    typo = ros.run("haql_localization", "mcl", "--ros-args", "-p", "max_particle:=100")
    assert typo.wait(60.0) == 2 and "max_particle" in typo.log()
    invalid = ros.run("haql_localization", "mcl", "--ros-args", "-p", "min_particles:=500", "-p", "max_particles:=100")
    assert invalid.wait(60.0) == 2 and "min_particles" in invalid.log() and "Traceback" not in invalid.log()


def test_poses_follow_ground_truth_with_the_sensor_stamps(ros):
    ros.run("haql_sim", "simulator", "--ros-args", "-p", "seed:=4")
    mcl = ros.run("haql_localization", "mcl", "--ros-args", "-p", "seed:=2", "-p", "particle_cloud_every:=1")
    poses = ros.collect(PoseWithCovarianceStamped, "mcl_pose", RELIABLE)
    clouds = ros.collect(PoseArray, "particle_cloud", SENSOR)
    truth = ros.collect(Odometry, "ground_truth", RELIABLE)
    act = ros.wait_for_service(ExecuteAction, "execute_action", timeout=60.0)
    reset = ros.wait_for_service(ResetRobot, "reset")
    nomotion = ros.wait_for_service(Empty, "request_nomotion_update", timeout=60.0)
    relocalize = ros.wait_for_service(Empty, "reinitialize_global_localization")
    set_pose = ros.wait_for_service(SetInitialPose, "set_initial_pose")
    ros.wait_for_publisher_match(poses.subscription, timeout=60.0)
    ros.wait_for_publisher_match(truth.subscription)

    def pose_for(stamp):
        ros.wait_until(
            lambda: any(_ns(m.header.stamp) == stamp for m in poses),
            f"mcl_pose stamped {stamp}",
            timeout=150.0,
            watch=[mcl],
        )
        ros.wait_until(lambda: any(_ns(m.header.stamp) == stamp for m in truth), f"ground_truth {stamp}")
        p = next(m for m in poses if _ns(m.header.stamp) == stamp)
        t = next(m for m in truth if _ns(m.header.stamp) == stamp)
        pos = math.hypot(
            p.pose.pose.position.x - t.pose.pose.position.x, p.pose.pose.position.y - t.pose.pose.position.y
        )
        ang = abs(math.remainder(_yaw(p.pose.pose.orientation) - _yaw(t.pose.pose.orientation), 2 * math.pi))
        return p, pos, ang

    req = ResetRobot.Request(random_pose=False)
    req.pose.x, req.pose.y, req.pose.theta = 2.0, 1.5, 0.3
    res = call_service(reset, req, ros.executor, 20.0)
    assert res.success
    # Start-up race (as in the learner node): mcl's odom/sonar subscriptions may not be matched with the
    # simulator's publishers yet when the first reset publishes, and volatile messages sent before the match
    # are gone. Re-send the reset (same pose) until mcl answers one; every later message is then delivered.
    for _ in range(20):
        stamp = _ns(res.stamp)
        try:
            ros.wait_until(
                lambda s=stamp: any(_ns(m.header.stamp) == s for m in poses),
                "first mcl_pose",
                timeout=10.0,
                watch=[mcl],
            )
            break
        except HarnessError as exc:
            if "timed out" not in str(exc):
                raise
        res = call_service(reset, req, ros.executor, 20.0)
        assert res.success
    else:
        raise AssertionError("mcl never answered a reset within 200 s")
    errors = []
    for code in [0, 2, 0, 3, 3, 0, 1, 2, 0, 0, 3, 0]:
        res = call_service(act, ExecuteAction.Request(action=code), ros.executor, 20.0)
        assert res.success
        msg, pos, ang = pose_for(_ns(res.stamp))
        assert msg.header.frame_id == "map"
        errors.append((pos, ang))
    # global localization (10,000 particles) from the first update, then tracking
    assert all(p < 0.2 and a < 0.15 for p, a in errors[6:]), errors
    assert msg.pose.covariance[0] > 0 and msg.pose.covariance[35] > 0
    ros.wait_until(lambda: len(clouds) > 0, "particle_cloud")
    assert 100 <= len(clouds[-1].poses) <= 10000

    # request_nomotion_update publishes once more with the last sensor stamp
    n = len(poses)
    call_service(nomotion, Empty.Request(), ros.executor, 20.0)
    ros.wait_until(lambda: len(poses) > n, "nomotion mcl_pose")
    assert _ns(poses[-1].header.stamp) == _ns(res.stamp)

    # set_initial_pose: outside the map is refused, a pose inside is accepted
    bad = SetInitialPose.Request()
    bad.pose.pose.position.x, bad.pose.pose.position.y = 25.0, 3.0
    out = call_service(set_pose, bad, ros.executor, 20.0)
    assert not out.success and "outside the map" in out.message
    good = SetInitialPose.Request()
    good.pose.pose.position.x, good.pose.pose.position.y = 7.0, 8.0
    good.pose.pose.orientation.z, good.pose.pose.orientation.w = math.sin(0.5), math.cos(0.5)  # yaw 1.0
    good.pose.covariance[0] = good.pose.covariance[7] = 0.01
    good.pose.covariance[35] = 0.01
    out = call_service(set_pose, good, ros.executor, 20.0)
    assert out.success and abs(out.estimate.x - 7.0) < 0.3 and abs(out.estimate.y - 8.0) < 0.3
    assert abs(math.remainder(out.estimate.theta - 1.0, 2 * math.pi)) < 0.3
    spread = call_service(set_pose, SetInitialPose.Request(global_localization=True), ros.executor, 20.0)
    assert spread.success
    call_service(set_pose, good, ros.executor, 20.0)  # back to the bogus pose: relocalization must undo it

    # global relocalization after the bogus initial pose: the sonar pulls the estimate back to the truth
    call_service(relocalize, Empty.Request(), ros.executor, 20.0)
    for code in [2, 0, 3, 0, 2, 2]:
        res = call_service(act, ExecuteAction.Request(action=code), ros.executor, 20.0)
        _, pos, ang = pose_for(_ns(res.stamp))
    assert pos < 0.2 and ang < 0.15

    # a sonar/odom pair with mismatched sonar arrays is logged and ignored; the node keeps tracking
    pub_sonar = ros.node.create_publisher(SonarArray, "sonar", RELIABLE)
    pub_odom = ros.node.create_publisher(Odometry, "odom", RELIABLE)
    ros.wait_for_subscription_match(pub_sonar)
    ros.wait_for_subscription_match(pub_odom)
    stamp = res.stamp
    stamp.nanosec += 1
    broken = SonarArray(ranges=[1.0, 2.0], beam_angles=[0.0, 0.1, 0.2], cone_width=0.26, min_range=0.1, max_range=5.0)
    broken.header.stamp = stamp
    odom = Odometry()
    odom.header.stamp = stamp
    odom.pose.pose.orientation.w = 1.0
    pub_odom.publish(odom)
    pub_sonar.publish(broken)
    ros.wait_until(lambda: "2 ranges but 3 beam angles" in mcl.log(), "error log of the broken sonar message")
    res = call_service(act, ExecuteAction.Request(action=0), ros.executor, 20.0)
    _, pos, _ = pose_for(_ns(res.stamp))
    assert pos < 0.2 and mcl.alive()
