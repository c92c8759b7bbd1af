"""The optimum of the robot task (haql_sim.optimum): hand-counted maps, a brute-force search, the default arena."""

from __future__ import annotations

import math

import numpy as np
import pytest
from haql_core.robot import MacroAction, Pose2D
from haql_sim.core import SimConfig, Simulator
from haql_sim.optimum import OptimalActions
from PIL import Image

EXACT = {"actuation_distance_std": 0.0, "actuation_heading_std": 0.0}


def _map(tmp_path, name: str, free_boxes, size) -> str:
    """A map_server map (0.05 m pixels) that is free inside ``free_boxes`` (x0, y0, x1, y1) and walls elsewhere."""
    w, h = round(size[0] / 0.05), round(size[1] / 0.05)
    img = np.zeros((h, w), dtype=np.uint8)
    xc, yc = (np.arange(w) + 0.5) * 0.05, (np.arange(h) + 0.5) * 0.05
    for x0, y0, x1, y1 in free_boxes:
        img[np.ix_((yc > y0) & (yc < y1), (xc > x0) & (xc < x1))] = 254
    Image.fromarray(img[::-1]).save(tmp_path / f"{name}.pgm")  # image row 0 is the top (largest y)
    y = tmp_path / f"{name}.yaml"
    y.write_text(
        f"image: {name}.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    return str(y)


def _brute_force(step, start, goal, depth):
    """Fewest actions to the goal by breadth-first search over the exact poses (no lattice), ``step(pose, a)``."""
    frontier, seen = [start], {tuple(round(v, 6) for v in start)}
    for d in range(1, depth + 1):
        nxt = []
        for p in frontier:
            for a in range(4):
                q = tuple(float(v) for v in step(p, a))
                if goal[0] <= q[0] <= goal[1] and goal[2] <= q[1] <= goal[3]:
                    return d
                k = tuple(round(v, 6) for v in q)
                if k not in seen:
                    seen.add(k)
                    nxt.append(q)
        frontier = nxt
    return math.inf


def test_straight_corridor_takes_n_moves(tmp_path):
    yaml = _map(tmp_path, "corridor", [(0.1, 0.1, 4.9, 1.1)], (5.0, 1.2))
    goal = (3.9, 4.4, 0.1, 1.1)
    opt = OptimalActions(SimConfig(map_yaml=yaml), goal=goal, cache_dir=False)
    r = opt.evaluate(0.7, 0.6, 0.0)  # 0.7 + 7 x 0.5 = 4.2 is the first x inside [3.9, 4.4]
    assert r.optimal_steps == 7 and r.executed_steps == 7
    assert 7 < r.epsilon_greedy_steps < 10  # ε-greedy costs a little more than the optimum
    assert r.path.shape == (8, 3) and r.path[-1, 0] == pytest.approx(4.2)
    back = opt.evaluate(0.7, 0.6, math.pi)  # facing away: BACK is as good as AHEAD (7 moves)
    assert back.optimal_steps == 7
    assert _brute_force(lambda p, a: opt._step(*p, a), (0.7, 0.6, 0.0), goal, 6) == math.inf
    opt.close()


@pytest.mark.parametrize("rule", ["turnable", "contact"])
def test_l_shaped_corridor_takes_the_moves_plus_the_turns(tmp_path, rule):
    # east leg y in [0.1, 1.6], north leg x in [1.9, 3.9]; the goal is across the top of the north leg
    yaml = _map(tmp_path, "ell", [(0.1, 0.1, 3.9, 1.6), (1.9, 0.1, 3.9, 3.9)], (4.0, 4.0))
    goal = (1.9, 3.9, 3.0, 3.5)
    cfg = SimConfig(map_yaml=yaml, translation_stop=rule, **EXACT)
    opt = OptimalActions(cfg, goal=goal, cache_dir=False)
    r = opt.evaluate(0.6, 0.85, 0.0)
    # the path found is executed move for move by the simulator itself and reaches the goal
    turns = np.abs(np.diff(r.path[:, 2])) > 1e-9
    with Simulator(cfg) as sim:
        sim.reset(Pose2D(0.6, 0.85, 0.0))
        for p0, p1 in zip(r.path[:-1], r.path[1:]):
            turn = abs(p1[2] - p0[2]) > 1e-9
            a = MacroAction.TURN_LEFT if turn else MacroAction.AHEAD
            q = sim.execute(a).true_pose
            assert (q.x, q.y) == pytest.approx((p1[0], p1[1]), abs=1e-9)
        assert goal[0] <= q.x <= goal[1] and goal[2] <= q.y <= goal[3]
    # and nothing shorter exists (breadth-first search over the exact poses)
    n = int(r.executed_steps)
    step = lambda p, a: opt._step(*p, a)  # noqa: E731
    assert _brute_force(step, (0.6, 0.85, 0.0), goal, n - 1) == math.inf
    assert abs(r.optimal_steps - n) <= 1  # the lattice value, within one action
    if rule == "turnable":
        # by hand: 4 left turns (1.4 rad) to head north, 7 moves of 0.5 m round the corner (2.2 m up, 1.9 across)
        assert n == r.optimal_steps == 11 and turns.sum() == 4 and (~turns).sum() == 7
    else:  # at contact the body may pass closer to the corner: 3 turns (1.05 rad) and 7 moves suffice
        assert n == 10 and turns.sum() == 3 and (~turns).sum() == 7
    assert r.epsilon_greedy_steps > n - 1
    opt.close()


def test_default_arena_optimum_is_consistent_and_cached(tmp_path):
    cfg = SimConfig(seed=4)
    opt = OptimalActions(cfg, cache_dir=tmp_path)
    assert len(list(tmp_path.glob("optimum_*.npz"))) == 1
    again = OptimalActions(cfg, cache_dir=tmp_path)  # loads the cache
    np.testing.assert_array_equal(opt.values, again.values)
    other = OptimalActions(SimConfig(translation_stop="turnable"), cache_dir=tmp_path)
    assert len(list(tmp_path.glob("optimum_*.npz"))) == 2  # other kinematics, other cache entry
    with Simulator(cfg) as sim:
        rows = []
        for _ in range(12):
            p = sim.reset().true_pose
            rows.append(opt.evaluate(p.x, p.y, p.theta))
    v = np.array([r.optimal_steps for r in rows])
    e = np.array([r.executed_steps for r in rows])
    t = np.array([r.epsilon_greedy_steps for r in rows])
    assert np.all(np.isfinite(v)) and np.all(np.abs(e - v) <= 3)  # the lattice against exact searches
    assert np.all(t > v) and 10 < v.mean() < 30
    for o in (opt, again, other):
        o.close()
