"""The optimum of the Sec. 6.3 task: fewest macro-actions to the goal over the simulator's noise-free kinematics.

Bianchi et al. (2008) report HAQL's steps to the goal (Table III) without the optimum they could be compared
with; the grid report's "ε-greedy optimum" is the model here (issue 12). For a start pose:

* **V*** -- the fewest macro-actions (AHEAD, BACK, TURN_LEFT, TURN_RIGHT) that bring the robot into the goal
  region, with the simulator's own motion and collision code (:func:`haql_sim.kernels.macro_action_motion`,
  the ``translation_stop`` rule included) and no actuation noise;
* **T*** -- the expected number of actions of that optimal policy run ε-greedily (Eq. (10): with probability ε
  a uniformly random action), the best any ε-greedy learner can do on average with perfect localization.

Both come from dynamic programming on a pose lattice (default 0.05 m x 0.05 m x 72 headings; a 0.35 rad turn is
4.01 heading bins, so the headings a run visits stay within 0.05 rad of lattice headings over a dozen turns):
every node's four noise-free successors are computed once and snapped to the nearest collision-free node, V
by relaxation, T by policy evaluation. A start pose's own four successors are computed exactly, so the start
needs no snapping. :meth:`OptimalActions.evaluate` also executes the lattice policy from the exact start with
the continuous kinematics (``executed_steps``): equal to V* where snapping changed nothing, an upper bound of
the true optimum everywhere. The lattice values are cached per arena and settings (``HAQL_CACHE_DIR``, default
``~/.cache/haql``); building them takes about a minute on the default arena.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from haql_core.occupancy_map import MapFormatError, OccupancyMap, load_map
from haql_core.robot import GOAL_REGION

from . import kernels, robot
from .arena import default_map_path
from .core import SimConfig, SimError
from .world import World, WorldError

__all__ = ["OptimalActions", "StartOptimum", "default_cache_dir"]

_VERSION = 1  # bump when the lattice construction changes (invalidates caches)
_UNREACHABLE = 1_000_000


def default_cache_dir() -> Path:
    """``$HAQL_CACHE_DIR``, else ``$XDG_CACHE_HOME/haql``, else ``~/.cache/haql``."""
    if os.environ.get("HAQL_CACHE_DIR"):
        return Path(os.environ["HAQL_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "haql"


@dataclass(frozen=True)
class StartOptimum:
    """The optimum from one start pose.

    Attributes:
        optimal_steps: V*, fewest actions to the goal (lattice dynamic programming); inf if unreachable.
        epsilon_greedy_steps: T*, expected actions of the optimal policy run ε-greedily.
        executed_steps: actions the lattice policy took from the exact start on the continuous noise-free
            kinematics (an achievable count, >= the true optimum); inf if it did not arrive within the cap.
        path: float64[executed_steps + 1, 3] poses of that execution.
    """

    optimal_steps: float
    epsilon_greedy_steps: float
    executed_steps: float
    path: np.ndarray


class OptimalActions:
    """V* and T* of the robot task on one arena (see the module docstring).

    Args:
        config: simulator settings whose noise-free kinematics are used (map, step, turn, ``translation_stop``).
        goal: goal region ``(x_min, x_max, y_min, y_max)``, metres (the paper's by default).
        epsilon: exploration rate of T* (0.1 in Sec. 6.3).
        resolution: lattice position spacing, metres.
        headings: lattice headings.
        cache_dir: where lattice values are cached (None = :func:`default_cache_dir`; ``False`` = no cache).
        occupancy: the arena as an :class:`OccupancyMap` (e.g. a bag's recorded ``map``) instead of
            ``config.map_yaml``.

    Raises:
        SimError: bad map or settings.
    """

    def __init__(
        self,
        config: SimConfig | None = None,
        goal=GOAL_REGION,
        epsilon: float = 0.1,
        resolution: float = 0.05,
        headings: int = 72,
        cache_dir: Path | None | bool = None,
        occupancy: OccupancyMap | None = None,
    ):
        self.config = config = config or SimConfig()
        config.validate()
        if not (0.0 <= epsilon <= 1.0 and resolution > 0.0 and headings >= 8):
            raise SimError(
                f"optimum: bad lattice settings (epsilon {epsilon}, resolution {resolution}, headings {headings})"
            )
        self.goal = np.asarray(goal, dtype=np.float64)
        self.epsilon, self.resolution, self.headings = float(epsilon), float(resolution), int(headings)
        map_path = Path(config.map_yaml) if config.map_yaml else default_map_path()
        try:
            occ = occupancy if occupancy is not None else load_map(map_path)
            self._world = World(occ, dynamic=False, urdf=config.urdf or None)
        except (MapFormatError, WorldError) as exc:
            raise SimError(str(exc)) from None
        w = self._world
        self._ox, self._oy = (float(v) for v in occ.origin)
        self._nx = int(round(occ.width / resolution))
        self._ny = int(round(occ.height / resolution))
        self._motion = (
            float(config.step_distance),
            float(config.turn_angle),
            float(config.substep_distance),
            float(config.substep_angle),
            float(config.contact_tolerance),
            robot.BODY_LENGTH / 2,
            robot.BODY_WIDTH / 2,
            config.translation_stop == "turnable",
            w.clearance,
            float(occ.origin[0]),
            float(occ.origin[1]),
            float(occ.resolution),
            w.boxes,
        )
        self._valid = self._valid_nodes()
        self.values, self.expected = self._load_or_build(cache_dir)

    # ------------------------------------------------------------------------------------------ public
    def close(self) -> None:
        """Release the pybullet client."""
        self._world.close()

    def evaluate(self, x: float, y: float, theta: float, max_steps: int = 500) -> StartOptimum:
        """V*, T* and the executed optimal path from the start pose ``(x, y, theta)``."""
        succ = [self._successor(x, y, theta, a) for a in range(4)]
        vals = [self._value(j) for j in succ]
        v = 1.0 + min(vals) if min(vals) < _UNREACHABLE else math.inf
        greedy = int(np.argmin(vals))
        exp = [self._expected(j) for j in succ]
        if math.isfinite(v):
            # as the lattice kernel: a random action into a node with no route to the goal stays at the start
            good = [e for e in exp if math.isfinite(e)]
            stuck = self.epsilon * (4 - len(good)) / 4.0
            t = (1.0 + (1.0 - self.epsilon) * exp[greedy] + self.epsilon * sum(good) / 4.0) / (1.0 - stuck)
        else:
            t = math.inf
        path, executed = self._execute(x, y, theta, max_steps)
        return StartOptimum(optimal_steps=v, epsilon_greedy_steps=t, executed_steps=executed, path=path)

    # --------------------------------------------------------------------------------------- internals
    def _valid_nodes(self) -> np.ndarray:
        nx, ny, nh, res = self._nx, self._ny, self.headings, self.resolution
        valid = np.zeros((ny, nx, nh), dtype=bool)
        hl, hw, boxes = robot.BODY_LENGTH / 2, robot.BODY_WIDTH / 2, self._world.boxes
        thetas = [float(kernels._wrap(k * 2.0 * math.pi / nh)) for k in range(nh)]
        for iy in range(ny):
            y = self._oy + (iy + 0.5) * res
            for ix in range(nx):
                x = self._ox + (ix + 0.5) * res
                if self._world.clearance_at(x, y) > robot.CIRCUMSCRIBED_RADIUS + 0.01:
                    valid[iy, ix, :] = True
                    continue
                for k, t in enumerate(thetas):
                    valid[iy, ix, k] = not kernels.footprint_hits_boxes(x, y, t, hl, hw, boxes)
        return valid

    def _cache_key(self) -> str:
        fields = {
            k: getattr(self.config, k)
            for k in (
                "step_distance",
                "turn_angle",
                "substep_distance",
                "substep_angle",
                "contact_tolerance",
                "translation_stop",
            )
        }
        h = hashlib.sha256()
        h.update(
            json.dumps(
                {
                    "version": _VERSION,
                    "fields": fields,
                    "goal": self.goal.tolist(),
                    "epsilon": self.epsilon,
                    "resolution": self.resolution,
                    "headings": self.headings,
                    "body": [robot.BODY_LENGTH, robot.BODY_WIDTH],
                    "origin": [self._ox, self._oy],
                    "size": [self._nx, self._ny],
                },
                sort_keys=True,
            ).encode()
        )
        h.update(np.ascontiguousarray(self._world.boxes).tobytes())
        return h.hexdigest()[:24]

    def _load_or_build(self, cache_dir) -> tuple[np.ndarray, np.ndarray]:
        path = None
        if cache_dir is not False:
            path = Path(cache_dir or default_cache_dir()) / f"optimum_{self._cache_key()}.npz"
            try:
                with np.load(path, allow_pickle=False) as z:
                    return z["values"], z["expected"]
            except (OSError, KeyError, ValueError):
                pass  # missing or unreadable cache: rebuild it
        succ = kernels.lattice_transitions(
            self._nx,
            self._ny,
            self.headings,
            self._ox,
            self._oy,
            self.resolution,
            self._valid,
            *self._motion,
            self.goal,
        )
        values = kernels.lattice_values(succ, _UNREACHABLE)
        expected = kernels.lattice_epsilon_greedy_steps(succ, values, _UNREACHABLE, self.epsilon, 1e-7, 100_000)
        if path is not None:
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_name(path.name + f".tmp{os.getpid()}.npz")
                np.savez_compressed(tmp, values=values, expected=expected)
                tmp.replace(path)
            except OSError:
                pass  # a read-only cache only costs the rebuild next time
        return values, expected

    def _step(self, x: float, y: float, theta: float, action: int) -> tuple[float, float, float]:
        return kernels.noise_free_action(x, y, theta, action, *self._motion)

    def _successor(self, x: float, y: float, theta: float, action: int) -> int:
        x1, y1, t1 = self._step(x, y, theta, action)
        g = self.goal
        if g[0] <= x1 <= g[1] and g[2] <= y1 <= g[3]:
            return kernels.GOAL_NODE
        return int(
            kernels.lattice_node(
                x1, y1, t1, self._nx, self._ny, self.headings, self._ox, self._oy, self.resolution, self._valid
            )
        )

    def _value(self, node: int) -> float:
        if node == kernels.GOAL_NODE:
            return 0.0
        return float(self.values[node]) if node >= 0 else float(_UNREACHABLE)

    def _expected(self, node: int) -> float:
        if node == kernels.GOAL_NODE:
            return 0.0
        if node < 0 or self.values[node] >= _UNREACHABLE:
            return math.inf
        return float(self.expected[node])

    def _execute(
        self, x: float, y: float, theta: float, max_steps: int, max_expansions: int = 20_000
    ) -> tuple[np.ndarray, float]:
        """Best-first search over the exact continuous poses, guided by the lattice values (A* with h = V).

        Poses closer than 1 mm and 0.001 rad count as one. Returns the path found and its length (inf when the
        search ends without reaching the goal).
        """
        import heapq

        g = self.goal

        def key(p):
            return (round(p[0] * 1000), round(p[1] * 1000), round(p[2] * 1000))

        def h(p):
            vals = [self._value(self._successor(*p, a)) for a in range(4)]
            return 1.0 + min(vals)

        start = (float(x), float(y), float(theta))
        parent = {key(start): None}
        pose_of = {key(start): start}
        heap = [(h(start), 0, key(start))]
        seen_g = {key(start): 0}
        for _ in range(max_expansions):
            if not heap:
                break
            _, depth, k = heapq.heappop(heap)
            if depth > seen_g[k] or depth >= max_steps:
                continue
            p = pose_of[k]
            for a in range(4):
                q = tuple(float(v) for v in self._step(*p, a))
                kq = key(q)
                if kq in seen_g and seen_g[kq] <= depth + 1:
                    continue
                seen_g[kq], parent[kq], pose_of[kq] = depth + 1, k, q
                if g[0] <= q[0] <= g[1] and g[2] <= q[1] <= g[3]:
                    path = [q]
                    while parent[kq] is not None:
                        kq = parent[kq]
                        path.append(pose_of[kq])
                    return np.asarray(path[::-1]), float(depth + 1)
                heapq.heappush(heap, (depth + 1 + h(q), depth + 1, kq))
        return np.asarray([start]), math.inf
