"""The maps of the grid-world experiments (Bianchi et al. (2008), Sec. 6.2, Figs 10, 13), shipped as package data."""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources

import numpy as np

from haql_core.gridworld import GridWorld
from haql_core.heuristic import heuristic_backpropagation

__all__ = [
    "MODIFIED_ENV_MAPS",
    "ROOM_CONFIGS",
    "HeuristicMismatch",
    "heuristic_mismatch",
    "load_world",
    "map_names",
    "map_text",
]

ROOM_CONFIGS = tuple(f"room_{k}" for k in range(1, 10))
"""The nine room configurations of Sec. 6.2.1 (Fig 10), goal in the upper-left corner."""

MODIFIED_ENV_MAPS = ("modified_env_open", "modified_env_closed")
"""Sec. 6.2.2 (Fig 13): the map of episodes 1-9 (both hallways open) and from episode 10 (right hallway closed)."""


def map_names() -> list[str]:
    """Names (without ``.txt``) of every shipped map."""
    root = resources.files(__package__) / "maps"
    return sorted(p.name[:-4] for p in root.iterdir() if p.name.endswith(".txt"))


def map_text(name: str) -> str:
    """ASCII text of the shipped map ``name`` (e.g. ``"room_3"``, ``"modified_env_closed"``)."""
    path = resources.files(__package__) / "maps" / f"{name}.txt"
    if not path.is_file():
        raise ValueError(f"unknown map {name!r}; shipped maps: {', '.join(map_names())}")
    return path.read_text(encoding="utf-8")


def load_world(name: str) -> GridWorld:
    """The shipped map ``name`` as a :class:`~haql_core.gridworld.GridWorld`."""
    return GridWorld.from_ascii(map_text(name), name=f"{name}.txt")


@dataclass(frozen=True)
class HeuristicMismatch:
    """How wrong a heuristic built before a map change is after it (Sec. 6.2.2, Fig 14).

    Attributes:
        states: number of start states (free, non-goal, goal reachable) of the changed map.
        with_heuristic: how many of them have a heuristic action.
        wrong: bool[S], start states of the changed map whose heuristic action is not a shortest-path action
            there (states without a heuristic action count as not wrong).
        longer: bool[S], start states whose shortest path to the goal is longer in the changed map.
    """

    states: int
    with_heuristic: int
    wrong: np.ndarray
    longer: np.ndarray

    @property
    def wrong_fraction(self) -> float:
        """Fraction of the start states with a heuristic action whose action is not optimal after the change."""
        return float(self.wrong.sum()) / max(self.with_heuristic, 1)

    @property
    def longer_fraction(self) -> float:
        """Fraction of the start states whose shortest path got longer."""
        return float(self.longer.sum()) / max(self.states, 1)


def heuristic_mismatch(before: GridWorld, after: GridWorld, policy: np.ndarray | None = None) -> HeuristicMismatch:
    """Compare a heuristic policy built on ``before`` with the optimal actions of ``after``.

    Args:
        before: the map the heuristic was built on.
        after: the changed map it is used on.
        policy: int[S] heuristic policy (-1 = none), e.g. the one a session extracted; default the
            Heuristic Backpropagation policy of ``before`` with full knowledge of its structure (first of
            the equally good actions in N, S, E, W order, as the sessions' own).
    """
    if policy is None:
        policy = heuristic_backpropagation(before, before.goal_states).policy
    policy = np.asarray(policy, dtype=np.int64)
    optimal = heuristic_backpropagation(after, after.goal_states).actions
    start = np.zeros(after.n_states, dtype=bool)
    start[after.start_states] = True
    has = start & (policy >= 0)
    wrong = np.zeros(after.n_states, dtype=bool)
    idx = np.flatnonzero(has)
    wrong[idx] = ~optimal[idx, policy[idx]]
    d0, d1 = before.goal_distance, after.goal_distance
    longer = start & ((d0 < 0) | (d1 > d0))
    return HeuristicMismatch(states=int(start.sum()), with_heuristic=int(has.sum()), wrong=wrong, longer=longer)
