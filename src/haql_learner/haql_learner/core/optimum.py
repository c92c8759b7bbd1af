"""The optimum next to the measured episodes: V* and T* of every episode's start pose (issue 12).

A thin layer between the analysis and :class:`haql_sim.optimum.OptimalActions` (the simulator's noise-free
kinematics on a pose lattice): for each episode whose start pose is known (``start_truth``), it adds
``optimal_steps`` (V*, the fewest actions, from a search over the exact kinematics) and
``epsilon_greedy_steps`` (T*, the optimal policy run ε-greedily) to the episode row, and keeps the optimal
path of the Fig 24 episodes. Start poses shared by paired sessions (Q-learning and HAQL) are evaluated once.
"""

from __future__ import annotations

import math

import numpy as np

from .metrics import RunData

__all__ = ["add_optimum"]


def add_optimum(data: RunData, episodes=(5, 6, 7, 8, 9), path_episode: int = 5, progress: bool = False) -> int:
    """Add V* and T* to the rows of ``episodes`` that have a start pose; returns how many starts were evaluated.

    The arena is the run's own (``data.walls``: a bag's recorded map, a results directory's map file), else
    ``data.settings["map"]`` or the default arena; ``data.settings`` also gives the simulator's
    ``translation_stop`` and the ``goal`` region (the defaults where absent), and the learner's ``epsilon``
    (0.1). Runs of the idealized model (``env`` ideal, ideal-arena) have no simulator optimum: nothing is added.

    Raises:
        ValueError: the arena cannot be loaded (the message names it).
    """
    rows = [
        e
        for e in data.episodes
        if int(e["episode"]) in episodes and all(math.isfinite(v) for v in e.get("start_truth", (math.nan,) * 3))
    ]
    st = data.settings
    if not rows or st.get("env", "sim") not in ("sim", "sim-truth"):
        return 0
    from haql_core.occupancy_map import OccupancyMap
    from haql_core.robot import GOAL_REGION
    from haql_sim.core import SimConfig, SimError
    from haql_sim.optimum import OptimalActions

    occupancy = None
    if data.walls is not None:
        occ, res, origin = data.walls
        occupancy = OccupancyMap(
            occupied=np.asarray(occ, dtype=bool),
            unknown=np.zeros(np.shape(occ), dtype=bool),
            resolution=float(res),
            origin=(float(origin[0]), float(origin[1])),
        )
    try:
        planner = OptimalActions(
            SimConfig(
                map_yaml=st.get("map", "") or "",
                translation_stop=st.get("translation_stop", SimConfig.translation_stop),
            ),
            goal=tuple(st.get("goal", GOAL_REGION)),
            epsilon=float(st.get("epsilon", 0.1)),
            occupancy=occupancy,
        )
    except SimError as exc:
        raise ValueError(f"optimum: {exc}") from None
    cache: dict[tuple, object] = {}
    it = rows
    if progress:
        from tqdm import tqdm

        it = tqdm(rows, desc="optimum", unit="episode", leave=False)
    try:
        for e in it:
            start = tuple(float(v) for v in e["start_truth"])
            key = tuple(round(v, 9) for v in start)
            if key not in cache:
                cache[key] = planner.evaluate(*start)
            opt = cache[key]
            e["optimal_steps"] = opt.executed_steps if math.isfinite(opt.executed_steps) else opt.optimal_steps
            e["lattice_steps"] = opt.optimal_steps
            e["epsilon_greedy_steps"] = opt.epsilon_greedy_steps
            if int(e["episode"]) == path_episode:
                data.optimal_paths.setdefault((int(e["session"]), int(e["episode"])), opt.path)
    finally:
        planner.close()
    return len(cache)
