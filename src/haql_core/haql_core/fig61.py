"""Experiment of Sec. 6.1 ("Heuristics from Exploration" in execution time), ``haql-grid fig61``.

Writes into ``out``:

* ``fig4_optimal_policy.png`` -- policy iteration on the known map, all equally good actions (Fig. 4);
* ``fig5_structure.png`` -- Structure from Exploration after 100 Q-learning steps and after N episodes (Fig. 5);
* ``fig6_propagation_1goal.png`` / ``fig7_propagation_4goals.png`` -- first 24 Heuristic Backpropagation
  iterations from the goal in the upper right corner / from the four corners (Figs. 6, 7);
* ``fig8_heuristics.png`` -- final heuristics for 1 and 4 goals (Fig. 8);
* ``fig9_multigoal_free_room.png`` -- 2, 4, 5 and 25 goals in a wall-free room (Fig. 9);
* ``fig61.json`` (all numbers, configuration, versions) and ``fig61_arrays.npz`` (the arrays drawn).
"""

from __future__ import annotations

import json
import platform
from pathlib import Path

import numpy as np

from .dp import policy_iteration
from .gridworld import GridWorld
from .heuristic import heuristic_backpropagation
from .session import GridSession, LearnerParams

__all__ = ["corner_goals", "free_room_goal_sets", "run_fig61"]

PAPER = {
    "policy_iteration_iterations": 38,
    "policy_iteration_seconds": 811,
    "backprop_iterations_1goal": 71,
    "backprop_iterations_4goals": 27,
}


def corner_goals(world: GridWorld) -> np.ndarray:
    """State indices of the four corner cells (the free cell nearest to each corner, Fig. 7)."""
    out = []
    free = np.argwhere(~world.wall)
    for r, c in [
        (0, 0),
        (0, world.cols - 1),
        (world.rows - 1, 0),
        (world.rows - 1, world.cols - 1),
    ]:
        d = np.abs(free[:, 0] - r) + np.abs(free[:, 1] - c)
        rr, cc = free[np.argmin(d)]
        out.append(world.state(rr, cc))
    return np.unique(np.array(out))


def free_room_goal_sets(n: int) -> dict[int, list[tuple[int, int]]]:
    """Goal cells used for Fig. 9 in an n x n wall-free room (the paper does not give their positions).

    2: opposite corners; 4: the corners; 5: corners and centre; 25: a 5 x 5 lattice.
    """
    e = n - 1
    lattice = [int(np.clip(v, 0, e)) for v in np.linspace(n / 10, e - n / 10, 5).round()]
    return {
        2: [(0, e), (e, 0)],
        4: [(0, 0), (0, e), (e, 0), (e, e)],
        5: [(0, 0), (0, e), (e, 0), (e, e), (e // 2, e // 2)],
        25: [(r, c) for r in lattice for c in lattice],
    }


def _grid(n_panels, ncols):
    import matplotlib.pyplot as plt

    nrows = int(np.ceil(n_panels / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(2.0 * ncols, 2.0 * nrows))
    return fig, np.atleast_1d(axes).ravel()


def run_fig61(
    world: GridWorld,
    out: Path,
    structure_episodes: int = 100,
    seed: int = 0,
    panels: int = 24,
) -> dict:
    """Run the Sec. 6.1 experiment and write its figures and numbers into ``out``; returns the summary dict."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plotting import draw_policy, draw_structure

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    params = LearnerParams()  # γ 0.99, α 0.1, ε 0.1, +10 / -1 (Sec. 6.1)
    goal = world.goal_states

    # Fig. 4: policy iteration on the fully known map.
    opt = policy_iteration(world, params.gamma, params.goal_reward, params.step_reward)
    fig, ax = plt.subplots(figsize=(6, 6))
    draw_policy(
        ax,
        world,
        opt.best_actions,
        title=f"Fig. 4: policy iteration, {opt.iterations} iterations, {opt.seconds * 1e3:.1f} ms",
    )
    fig.savefig(out / "fig4_optimal_policy.png", dpi=130, bbox_inches="tight")
    plt.close(fig)

    # Fig. 5: Structure from Exploration (Q-learning, 10% exploration).
    ss = np.random.SeedSequence(seed).spawn(2)
    short = GridSession(world, "q", LearnerParams(max_steps_per_episode=100), ss[0])
    while short.env_steps < 100:  # exactly 100 training steps, over several episodes if a goal is hit early
        short.params = LearnerParams(max_steps_per_episode=100 - short.env_steps)
        short.run_episode()
    known_100_steps = short.structure.visited()
    sess = GridSession(world, "haql", params, ss[1])
    ep_steps = sess.run_episodes(structure_episodes)
    sketch = sess.structure.sketch(extra_known=goal)
    fig, axes = plt.subplots(1, 2, figsize=(8, 4))
    draw_structure(
        axes[0],
        world,
        known_100_steps,
        title=f"after {short.env_steps} steps: {int(known_100_steps.sum())} cells visited",
    )
    draw_structure(
        axes[1],
        world,
        sketch.known,
        title=f"after {structure_episodes} episodes ({sess.env_steps} steps): {int(sketch.known.sum())} cells",
    )
    fig.suptitle("Fig. 5: Structure from Exploration (black = visited)")
    fig.savefig(out / "fig5_structure.png", dpi=130, bbox_inches="tight")
    plt.close(fig)

    # Figs. 6-8: Heuristic Backpropagation over the extracted structure.
    hp1 = heuristic_backpropagation(sketch, goal)
    corners = corner_goals(world)
    sketch4 = sess.structure.sketch(extra_known=corners)
    hp4 = heuristic_backpropagation(sketch4, corners)
    for hp, goals_, fname, label in [
        (hp1, goal, "fig6_propagation_1goal.png", "Fig. 6"),
        (hp4, corners, "fig7_propagation_4goals.png", "Fig. 7"),
    ]:
        fig, axes = _grid(panels, 6)
        w = world.with_goals(goals_)
        for k, ax in enumerate(axes, start=1):
            draw_policy(ax, w, hp.up_to(k), title=f"iteration {k}")
        fig.suptitle(f"{label}: Heuristic Backpropagation, first {panels} of {hp.n_iterations} iterations")
        fig.savefig(out / fname, dpi=110, bbox_inches="tight")
        plt.close(fig)
    fig, axes = plt.subplots(1, 2, figsize=(10, 5))
    draw_policy(axes[0], world, hp1.policy, title=f"(a) one goal, {hp1.n_iterations} iterations")
    draw_policy(
        axes[1],
        world.with_goals(corners),
        hp4.policy,
        title=f"(b) four goals, {hp4.n_iterations} iterations",
    )
    fig.suptitle("Fig. 8: heuristics from the structure of Fig. 5")
    fig.savefig(out / "fig8_heuristics.png", dpi=130, bbox_inches="tight")
    plt.close(fig)

    # Fig. 9: multiple goals in a wall-free room of the same size (full knowledge).
    n = world.rows
    room = GridWorld(np.zeros((n, world.cols), bool), _one_goal(n, world.cols), name="wall-free room")
    fig9 = {}
    fig, axes = plt.subplots(1, 4, figsize=(16, 4.4))
    for ax, (k, cells) in zip(axes, free_room_goal_sets(min(n, world.cols)).items()):
        w = room.with_goals(np.array(cells))
        hp = heuristic_backpropagation(w, w.goal_states)
        fig9[str(k)] = {
            "goals": [list(map(int, c)) for c in cells],
            "iterations": hp.n_iterations,
        }
        draw_policy(ax, w, hp.policy, title=f"{k} goals, {hp.n_iterations} iterations")
    fig.suptitle("Fig. 9: Heuristic Backpropagation with many goals, wall-free room")
    fig.savefig(out / "fig9_multigoal_free_room.png", dpi=110, bbox_inches="tight")
    plt.close(fig)

    # Agreement of the heuristic with the optimal policy (Sec. 6.1.2: "the same optimal policy ... is produced").
    has = hp1.policy >= 0
    agree = opt.best_actions[np.flatnonzero(has), hp1.policy[has]]
    all_opt = hp1.actions[has] == opt.best_actions[has]
    summary = {
        "map": world.name,
        "rows": world.rows,
        "cols": world.cols,
        "seed": seed,
        "params": params.to_dict(),
        "paper": PAPER,
        "policy_iteration": {"iterations": opt.iterations, "seconds": opt.seconds},
        "structure": {
            "steps_short_run": short.env_steps,
            "cells_visited_short_run": int(known_100_steps.sum()),
            "episodes": structure_episodes,
            "env_steps": sess.env_steps,
            "cells_known": int(sketch.known.sum()),
            "free_cells": int(world.is_free.sum()),
            "episode_steps_first10": [int(x) for x in ep_steps[:10]],
        },
        "backprop_1goal": {
            "iterations": hp1.n_iterations,
            "states_reached": int(has.sum() + len(goal)),
        },
        "backprop_4goals": {"goals": corners.tolist(), "iterations": hp4.n_iterations},
        "heuristic_vs_optimal": {
            "fraction_pi_H_optimal": float(agree.mean()) if agree.size else 0.0,
            "fraction_action_sets_equal": float(all_opt.all(axis=1).mean()) if agree.size else 0.0,
        },
        "fig9_free_room": fig9,
        "versions": {"python": platform.python_version(), "numpy": np.__version__},
    }
    np.savez_compressed(
        out / "fig61_arrays.npz",
        optimal_best_actions=opt.best_actions,
        optimal_values=opt.values,
        visits=sess.structure.visits,
        known_100_steps=known_100_steps,
        known=sketch.known,
        policy_1goal=hp1.policy,
        iteration_1goal=hp1.iteration,
        policy_4goals=hp4.policy,
        iteration_4goals=hp4.iteration,
    )
    (out / "fig61.json").write_text(json.dumps(summary, indent=1))
    return summary


def _one_goal(rows, cols):
    g = np.zeros((rows, cols), bool)
    g[0, cols - 1] = True
    return g
