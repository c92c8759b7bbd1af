"""The ROS-free robot core of haql_learner: state grid, structure, heuristic, learner, session, environments, results and figures (Sec. 6.3).

Nothing here imports rclpy, a node or a command-line module.
"""
