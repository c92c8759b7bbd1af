"""The ROS 2 nodes of haql_learner (``heuristic``, ``learner``) and their message conversions.

Thin layers over :mod:`haql_learner.core`.
"""
