"""The ROS-free robot core of haql_learner (Sec. 6.3).

State grid, structure, heuristic, learner, session, environments, results and figures.

Nothing here imports rclpy, a node or a command-line module.
"""
