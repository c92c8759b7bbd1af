"""HAQL learner and heuristic nodes, python launcher, in-process driver and bag analysis.

The robot experiment of Bianchi et al. (2008), Sec. 6.3; see ``src/haql_learner/README.md``.
"""
