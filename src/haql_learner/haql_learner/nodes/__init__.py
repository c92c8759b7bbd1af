"""The ROS 2 nodes of haql_learner (``heuristic``, ``learner``) and their message conversions: thin layers over :mod:`haql_learner.core`."""
