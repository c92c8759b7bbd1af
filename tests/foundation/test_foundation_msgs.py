"""haql_msgs across two processes: publish/subscribe round trip and service calls."""

import signal

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose2D
from haql_msgs.msg import SonarArray
from haql_msgs.srv import ExecuteAction, ResetRobot

from foundation import msggen
from haql_ros.qos import LOSSLESS
from haql_ros.service import ServiceCaller


def test_sonar_array_round_trip_through_another_process(ros):
    echo = ros.run_helper("echo_node.py")
    received = ros.collect(SonarArray, "/echo/out", LOSSLESS)
    pub = ros.node.create_publisher(SonarArray, "/echo/in", LOSSLESS)
    ros.wait_for_subscription_match(pub, watch=[echo])
    ros.wait_for_publisher_match(received.subscription, watch=[echo])
    sent = [msggen.message("/test/sonar", i) for i in range(25)]
    for m in sent:
        pub.publish(m)
    ros.wait_until(lambda: len(received) >= len(sent), "25 echoed SonarArray messages", watch=[echo])
    assert [msggen.plain(m) for m in received] == [msggen.plain(m) for m in sent]
    assert received[3].header.frame_id == "base_link" and len(received[3].ranges) == 8


def test_execute_action_and_reset_services_across_processes(ros):
    echo = ros.run_helper("echo_node.py")
    ros.wait_for_service(ExecuteAction, "/echo/execute_action", watch=[echo])
    execute = ServiceCaller(ros.node, ExecuteAction, "/echo/execute_action", executor=ros.executor)
    reset = ServiceCaller(ros.node, ResetRobot, "/echo/reset", executor=ros.executor)
    execute.wait_ready()
    reset.wait_ready()
    actions = [i % 4 for i in range(40)]
    responses = [execute(ExecuteAction.Request(action=a)) for a in actions]
    assert [r.step for r in responses] == list(range(1, 41))
    assert [r.bumped for r in responses] == [a == ExecuteAction.Request.BACK for a in actions]
    assert all(r.success for r in responses)
    assert responses[6].stamp == Time(sec=7, nanosec=actions[6])

    bad = execute(ExecuteAction.Request(action=9))
    assert not bad.success and "9" in bad.message

    pose = Pose2D(x=1.5, y=-2.25, theta=0.5)
    res = reset(ResetRobot.Request(random_pose=False, pose=pose))
    assert res.success and res.pose == pose
    assert execute(ExecuteAction.Request(action=0)).step == 1

    # The shared main() pattern: SIGTERM ends the node cleanly with exit code 0.
    assert echo.stop(signal.SIGTERM) == 0
