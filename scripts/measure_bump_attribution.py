"""How often a bump's failure record goes to a direction the robot was not heading along (issue 7 note).

Run: ``./haql exec python scripts/measure_bump_attribution.py [--sessions 10] [--seed 0]``.

``StructureFromExploration.observe`` attributes a bumped translation to the nearest of the four cardinal
directions of the heading. When the robot bumps while heading diagonally (e.g. 40 deg off east, along a wall
to the north-east), the record can go against a free neighbour. This script runs the first four HAQL
episodes (the ones the heuristic is built from) of ``--sessions`` in-process sessions on the 10 m arena with
MCL, and compares the heuristic built from the records as they are with one built after dropping every
failure record whose heading was more than ``--max-offset`` degrees off its cardinal direction.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from tqdm import tqdm

from haql_learner.core.session import robot_session_seeds
from haql_core.robot import MacroAction
from haql_learner.core.heuristic import NO_ACTION, build_robot_heuristic
from haql_learner.core.learner import LearnerConfig
from haql_learner.core.session import run_session
from haql_learner.core.simulated import SimulatedRobot, SimulatedRobotConfig
from haql_learner.core.state import GoalRegion, StateSpace
from haql_learner.core.structure import direction_of_angle, translation_heading


class _Stop(Exception):
    pass


def one_session(seed: int, session: int, max_offset: float) -> dict:
    space, goal = StateSpace(), GoalRegion()
    lss, sim_seed, mcl_seed = robot_session_seeds(seed, session)
    env = SimulatedRobot(SimulatedRobotConfig(sim_seed=sim_seed, mcl_seed=mcl_seed))
    cfg = LearnerConfig(algorithm="haql", episodes=4)
    bumps, prev = [], {}

    def on_step(r):
        if r.bumped and r.action in (MacroAction.AHEAD, MacroAction.BACK) and r.step > 1:
            theta = translation_heading(prev["theta"], 1 if r.action == MacroAction.AHEAD else -1)
            d = direction_of_angle(theta)
            off = abs((theta - d * math.pi / 2 + math.pi) % (2 * math.pi) - math.pi)
            cell = space.cell_xy(*prev["xy"])
            bumps.append((cell, d, off, space.cell_xy(*r.estimate[:2]) == cell))
        prev["theta"], prev["xy"] = r.estimate[2], r.estimate[:2]

    out = {}

    def provider(structure):
        h = build_robot_heuristic(structure, goal, cfg.visit_threshold, cfg.min_moves)
        fail = structure.failures.copy()
        dropped = 0
        for (cx, cy), d, off, same_cell in bumps:
            if same_cell and off > max_offset and structure.failures[cy, cx, d] > 0:
                structure.failures[cy, cx, d] -= 1
                dropped += 1
        h2 = build_robot_heuristic(structure, goal, cfg.visit_threshold, cfg.min_moves)
        edges = structure.passable(cfg.visit_threshold, cfg.min_moves)
        structure.failures[:] = fail
        edges0 = structure.passable(cfg.visit_threshold, cfg.min_moves)
        differ = int(np.sum(h.policy != h2.policy))
        out.update(
            bumps=len(bumps),
            diagonal=sum(b[2] > max_offset for b in bumps),
            dropped=dropped,
            failure_records=int(fail.sum()),
            edges=int(edges0.sum()) // 2,
            edges_gained=int(np.sum(edges & ~edges0)) // 2,
            defined=h.defined_cells,
            defined_alt=h2.defined_cells,
            policy_states_differ=differ,
            undefined_to_defined=int(np.sum((h.policy == NO_ACTION) & (h2.policy != NO_ACTION))),
        )
        raise _Stop

    try:
        run_session(
            env, cfg, np.random.default_rng(lss), space=space, goal=goal, on_step=on_step, heuristic_provider=provider
        )
    except _Stop:
        pass
    finally:
        env.close()
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sessions", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-offset", type=float, default=22.5, help="degrees off the cardinal direction")
    a = ap.parse_args()
    rows = [one_session(a.seed, k, math.radians(a.max_offset)) for k in tqdm(range(a.sessions), desc="sessions")]
    keys = list(rows[0])
    print("session " + " ".join(f"{k:>14s}" for k in keys))
    for k, r in enumerate(rows):
        print(f"{k:7d} " + " ".join(f"{r[c]:14d}" for c in keys))
    tot = {c: sum(r[c] for r in rows) for c in keys}
    print("total   " + " ".join(f"{tot[c]:14d}" for c in keys))
    print(
        f"bumps more than {a.max_offset:g} deg off a cardinal direction: {tot['diagonal']} of {tot['bumps']} "
        f"({100 * tot['diagonal'] / max(tot['bumps'], 1):.1f} %); dropping their records gains "
        f"{tot['edges_gained']} of {tot['edges']} passable edges and changes pi^H in "
        f"{tot['policy_states_differ']} states ({tot['undefined_to_defined']} newly defined)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
