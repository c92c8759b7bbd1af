"""Gymnasium environment of the grid world."""

import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env

from haql_core.env import ENV_ID, GridWorldEnv
from haql_core.gridworld import GridWorld

W = GridWorld.from_ascii("...G\n.#..\n....\n")


def test_check_env_passes():
    check_env(GridWorldEnv(W), skip_render_check=True)
    env = gym.make(ENV_ID, world=W, render_mode="ansi")
    check_env(env.unwrapped)
    assert "R" in env.unwrapped.render()
    assert gym.make(ENV_ID).unwrapped.world.rows == 25  # packaged Sec. 6.1 map by default


def test_dynamics_rewards_and_determinism():
    env = GridWorldEnv(W, max_episode_steps=50)
    obs, _ = env.reset(seed=3, options={"state": W.state(0, 1)})
    assert obs == 1
    obs, r, term, trunc, _ = env.step(2)  # E
    assert (obs, r, term) == (2, -1.0, False)
    obs, r, term, trunc, _ = env.step(2)
    assert (obs, r, term, trunc) == (3, 10.0, True, False)
    a, b = GridWorldEnv(W), GridWorldEnv(W)
    assert a.reset(seed=9)[0] == b.reset(seed=9)[0]
    starts = {GridWorldEnv(W).reset(seed=s)[0] for s in range(100)}
    assert starts == set(W.start_states.tolist())
    assert env.P[W.state(0, 2)][2] == [(1.0, 3, 10.0, True)]


def test_truncation():
    env = GridWorldEnv(W, max_episode_steps=2)
    env.reset(seed=0, options={"state": 8})
    env.step(3)
    *_, trunc, _ = env.step(3)
    assert trunc
    assert np.isscalar(env.observation_space.sample())


def test_forced_start_state_is_validated():
    import pytest

    env = GridWorldEnv(W)
    for bad in (W.state(1, 1), W.state(0, 3), -1, W.n_states):  # wall, goal, off the grid
        with pytest.raises(ValueError, match="options\\['state'\\]"):
            env.reset(seed=0, options={"state": bad})
    with pytest.raises(ValueError, match="max_episode_steps"):
        GridWorldEnv(W, max_episode_steps=-1)


def test_tabular_model_is_built_once_and_follows_set_world():
    env = GridWorldEnv(W)
    assert env.P is env.P  # not rebuilt (O(S) dict) on every access
    assert env.P[W.state(0, 2)][2] == [(1.0, 3, 10.0, True)]
    env.set_world(W.with_goals([(2, 0)]))
    assert env.P[W.state(0, 2)][2] == [(1.0, 3, -1.0, False)]
    assert env.P[W.state(1, 0)][1] == [(1.0, W.state(2, 0), 10.0, True)]
