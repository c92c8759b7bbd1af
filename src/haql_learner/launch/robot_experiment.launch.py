"""ROS 2 launch file of one robot-experiment session (for full ROS installs with ``ros2 launch``).

    ros2 launch haql_learner robot_experiment.launch.py algorithm:=haql episodes:=10 max_steps:=0 \
        sim_seed:=1 mcl_seed:=2 seed:=0 session:=0 bag:=bags/run.mcap

Starts simulator, mcl, heuristic, learner and the MCAP recorder; when the learner exits the whole launch
shuts down (the recorder closes the bag on SIGINT). The ``haql-launch`` python launcher does the same
without ``ros2 launch`` (and derives sim_seed/mcl_seed from seed and session like ``haql-robot``); it is
the tested path on this project's pip-only ROS installation, where the ``launch`` package is not available.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

ARGS = {
    "algorithm": "haql", "episodes": "10", "max_steps": "0", "eta": "5.0", "seed": "0", "session": "0",
    "sim_seed": "0", "mcl_seed": "0", "particles": "10000", "bag": "bags/robot_launch.mcap",
}


def generate_launch_description():
    """Simulator, localization, heuristic, learner and recorder; shutdown when the learner ends."""
    cfg = {k: LaunchConfiguration(k) for k in ARGS}
    learner = Node(package="haql_learner", executable="learner", name="learner", output="screen",
                   parameters=[{"algorithm": cfg["algorithm"], "episodes": cfg["episodes"],
                                "max_steps": cfg["max_steps"], "eta": cfg["eta"], "seed": cfg["seed"],
                                "session": cfg["session"], "wait_for_subscribers": 2}])
    return LaunchDescription([
        *[DeclareLaunchArgument(k, default_value=v) for k, v in ARGS.items()],
        Node(package="haql_ros", executable="recorder", name="recorder", parameters=[{"output": cfg["bag"]}]),
        Node(package="haql_sim", executable="simulator", name="simulator", parameters=[{"seed": cfg["sim_seed"]}]),
        Node(package="haql_localization", executable="mcl", name="mcl",
             parameters=[{"seed": cfg["mcl_seed"], "max_particles": cfg["particles"]}]),
        Node(package="haql_learner", executable="heuristic", name="heuristic",
             parameters=[{"eta": cfg["eta"], "wait_for_subscribers": 1}]),
        learner,
        RegisterEventHandler(OnProcessExit(target_action=learner, on_exit=[EmitEvent(event=Shutdown())])),
    ])
