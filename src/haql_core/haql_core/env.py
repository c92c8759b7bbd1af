"""Gymnasium wrapper of the grid worlds (Bianchi et al. (2008), Sec. 6)."""

from __future__ import annotations

from typing import ClassVar

import gymnasium as gym
from gymnasium import spaces

from .gridworld import GridWorld, packaged_map

__all__ = ["GridWorldEnv"]


class GridWorldEnv(gym.Env):
    """Grid-world navigation of Bianchi et al. (2008), Sec. 6.

    ## Description
    A robot moves on an N x M grid with (thick or thin) walls and one or more goal cells.

    ## Action Space
    ``Discrete(4)``: 0 = N (towards row 0), 1 = S, 2 = E, 3 = W, in global coordinates. A move into a wall or off
    the grid leaves the robot in place.

    ## Observation Space
    ``Discrete(rows * cols)``: the state index ``row * cols + col``.

    ## Starting State
    A uniformly random free non-goal cell from which a goal is reachable (``world.start_states``).

    ## Reward
    ``goal_reward`` (+10) on the step entering a goal, ``step_reward`` (-1) otherwise.

    ## Episode End
    Terminated when a goal is reached; truncated after ``max_episode_steps`` steps if that is > 0.

    ## References
    Bianchi, Ribeiro & Costa (2008), *Accelerating autonomous learning by using heuristic selection of actions*.

    Registered as ``haql_core/GridWorld-v0`` (``gymnasium.make("haql_core/GridWorld-v0", world=...)``, where
    ``world`` is a :class:`GridWorld` or a map path; default the packaged 25 x 25 room of Sec. 6.1).

    The tabular model is exposed for planning: ``P[s][a] = [(1.0, s', r, terminated)]``, as in ``CliffWalking``.
    """

    metadata: ClassVar[dict] = {"render_modes": ["ansi"], "render_fps": 4}

    def __init__(
        self,
        world: GridWorld | str | None = None,
        goal_reward: float = 10.0,
        step_reward: float = -1.0,
        max_episode_steps: int = 0,
        render_mode: str | None = None,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        if world is None:
            world = GridWorld.load(packaged_map("room25.txt"))
        elif not isinstance(world, GridWorld):
            world = GridWorld.load(world)
        if int(max_episode_steps) < 0:
            raise ValueError(f"max_episode_steps must be >= 0, got {max_episode_steps!r}")
        self.world = world
        self.goal_reward = float(goal_reward)
        self.step_reward = float(step_reward)
        self.max_episode_steps = int(max_episode_steps)
        self._P: dict | None = None
        self.render_mode = render_mode
        self.observation_space = spaces.Discrete(world.n_states)
        self.action_space = spaces.Discrete(4)
        self.s = int(world.start_states[0])
        self._steps = 0

    @property
    def P(self) -> dict:
        """Tabular model ``P[s][a] = [(prob, next_state, reward, terminated)]`` (built once per world)."""
        if self._P is not None:
            return self._P
        ns, g = self.world.next_state, self.world.is_goal
        self._P = {
            s: {
                a: [
                    (
                        1.0,
                        int(ns[s, a]),
                        self.goal_reward if g[ns[s, a]] else self.step_reward,
                        bool(g[ns[s, a]]),
                    )
                ]
                for a in range(4)
            }
            for s in range(self.world.n_states)
        }
        return self._P

    def set_world(self, world: GridWorld) -> None:
        """Change walls/goals (between episodes); the grid size must stay the same."""
        if world.n_states != self.world.n_states:
            raise ValueError("the new world must have the same size")
        self.world = world
        self._P = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode in a uniformly random start cell (``options={"state": s}`` forces one).

        Raises:
            ValueError: a forced state that is off the grid, a wall or a goal.
        """
        super().reset(seed=seed)
        if options and "state" in options:
            s = int(options["state"])
            w = self.world
            if not (0 <= s < w.n_states) or not w.is_free[s] or w.is_goal[s]:
                raise ValueError(f"options['state'] must be a free non-goal cell index in [0, {w.n_states}), got {s}")
            self.s = s
        else:
            st = self.world.start_states
            self.s = int(st[self.np_random.integers(len(st))])
        self._steps = 0
        return self.s, {}

    def step(self, action):
        """Move; returns ``(obs, reward, terminated, truncated, info)``."""
        a = int(action)
        if not 0 <= a < 4:
            raise ValueError(f"invalid action {action!r}")
        s2 = int(self.world.next_state[self.s, a])
        self.s = s2
        self._steps += 1
        terminated = bool(self.world.is_goal[s2])
        reward = self.goal_reward if terminated else self.step_reward
        truncated = (not terminated) and self.max_episode_steps > 0 and self._steps >= self.max_episode_steps
        return s2, reward, terminated, truncated, {}

    def render(self):
        """ANSI rendering with the robot as ``R``."""
        if self.render_mode != "ansi":
            return None
        rows = self.world.to_ascii().splitlines()
        r, c = self.world.cell(self.s)
        rows[r] = rows[r][:c] + "R" + rows[r][c + 1 :]
        return "\n".join(rows) + "\n"


ENV_ID = "haql_core/GridWorld-v0"
if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="haql_core.env:GridWorldEnv")
