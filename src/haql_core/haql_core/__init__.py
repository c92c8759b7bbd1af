"""ROS-free core of HAQL (Bianchi et al. 2008).

Grid worlds, Q-learning, HAL/HAQL, Structure from Exploration, Heuristic Backpropagation, dynamic programming
and the paper's grid experiments.

Main entry points (imported lazily by their modules, so ``import haql_core`` stays cheap):
``haql_core.gridworld.GridWorld``, ``haql_core.session.GridSession`` / ``LearnerParams`` / ``run_learning``,
``haql_core.heuristic.heuristic_backpropagation`` / ``heuristic_values``, ``haql_core.agents.TabularAgent``,
``haql_core.dp.policy_iteration``, ``haql_core.env.GridWorldEnv``; CLI ``haql-grid`` (``haql_core.cli``).
"""
