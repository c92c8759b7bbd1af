"""ROS 2 launch file of one robot-experiment session (for full ROS installs with ``ros2 launch``).

    ros2 launch haql_learner robot_experiment.launch.py algorithm:=haql episodes:=10 max_steps:=0 \
        seed:=0 session:=0 particles:=10000 bag:=bags/run.mcap

Starts simulator, mcl, heuristic, learner and the MCAP recorder with the parameters ``haql-launch`` gives one
session (:func:`haql_learner.cli.launcher.session_parameters`: the simulator and MCL seeds are derived from
``seed`` and ``session`` as in ``haql-robot``), so ``seed:=S session:=k`` runs haql-launch's session k; when
the learner exits the whole launch shuts down (the recorder closes the bag on SIGINT). ``haql-launch`` is the
tested path on this project's pip-only ROS installation, where the ``launch`` package is not available.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch_ros.actions import Node

ARGS = {
    "algorithm": "haql",
    "episodes": "10",
    "max_steps": "0",
    "eta": "5.0",
    "seed": "0",
    "session": "0",
    "particles": "10000",
    "timeout": "30.0",
    "bag": "bags/robot_launch.mcap",
}


def _session(context):
    """The nodes of the session, with the launch arguments' values (evaluated at launch time)."""
    from haql_learner.cli.launcher import session_parameters

    a = context.launch_configurations
    learner = {"episodes": int(a["episodes"]), "max_steps": int(a["max_steps"]), "eta": float(a["eta"])}
    params = session_parameters(
        a["algorithm"], int(a["session"]), int(a["seed"]), learner, int(a["particles"]), float(a["timeout"])
    )
    nodes = {
        name: Node(package=pkg, executable=name, name=name, output="screen", parameters=[params[name]])
        for pkg, name in (
            ("haql_sim", "simulator"),
            ("haql_localization", "mcl"),
            ("haql_learner", "heuristic"),
            ("haql_learner", "learner"),
        )
    }
    recorder = Node(package="haql_ros", executable="recorder", name="recorder", parameters=[{"output": a["bag"]}])
    shutdown = RegisterEventHandler(
        OnProcessExit(target_action=nodes["learner"], on_exit=[EmitEvent(event=Shutdown())])
    )
    return [recorder, *nodes.values(), shutdown]


def generate_launch_description():
    """Launch arguments, then the session's nodes (simulator, mcl, heuristic, learner, recorder)."""
    return LaunchDescription(
        [
            *[DeclareLaunchArgument(k, default_value=v) for k, v in ARGS.items()],
            OpaqueFunction(function=_session),
        ]
    )
