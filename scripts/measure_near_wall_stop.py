"""How the two ``translation_stop`` rules leave the robot at walls (issue 12): can it still turn?

Random walks in the default arena (70 % AHEAD, 10 % each other action; 300 episodes of 30 actions from random
resets, seed 3); after every AHEAD/BACK that stopped early (``bumped``), both 0.35 rad turns are tried from the
stop pose with the simulator's own contact test.

    ./haql exec python scripts/measure_near_wall_stop.py
"""

from __future__ import annotations

import numpy as np
from haql_sim.core import MacroAction, SimConfig, Simulator


def measure(rule: str, episodes: int = 300, steps: int = 30, seed: int = 3) -> dict:
    rng = np.random.default_rng(seed)
    stops = blocked_one = blocked_both = 0
    with (
        Simulator(SimConfig(seed=seed, translation_stop=rule)) as sim,
        Simulator(SimConfig(seed=seed, translation_stop=rule, actuation_heading_std=0.0)) as probe,
    ):
        for _ in range(episodes):
            sim.reset()
            for _ in range(steps):
                a = MacroAction.AHEAD if rng.random() < 0.7 else MacroAction(int(rng.integers(1, 4)))
                r = sim.execute(a)
                if not (r.bumped and a in (MacroAction.AHEAD, MacroAction.BACK)):
                    continue
                stops += 1
                blocked = 0
                for turn in (MacroAction.TURN_LEFT, MacroAction.TURN_RIGHT):
                    probe.reset(r.true_pose)
                    blocked += probe.execute(turn).bumped
                blocked_one += blocked >= 1
                blocked_both += blocked == 2
    return {"rule": rule, "stops": stops, "a turn blocked": blocked_one, "both turns blocked": blocked_both}


if __name__ == "__main__":
    for rule in ("contact", "turnable"):
        m = measure(rule)
        print(
            f"{rule:9s}: {m['stops']} stopped translations; afterwards a turn blocked in {m['a turn blocked']} "
            f"({100 * m['a turn blocked'] / max(m['stops'], 1):.1f} %), both turns in {m['both turns blocked']} "
            f"({100 * m['both turns blocked'] / max(m['stops'], 1):.1f} %)"
        )
