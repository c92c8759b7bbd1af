"""The commands of haql_learner.

haql-robot (in-process driver), haql-launch (node graph), haql-main, haql-analyze, haql-robot-bench.
"""
