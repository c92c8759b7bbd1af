"""Drawing grid worlds, policies (arrows on the grid) and structure sketches with matplotlib (Figs. 4-9, 14).

All functions draw on a given ``Axes``; callers choose the backend (the CLI uses Agg). Row 0 is drawn at the top,
as in the ASCII maps.
"""

from __future__ import annotations

import numpy as np

from .gridworld import ACTION_DELTAS, Action, GridWorld

__all__ = ["draw_policy", "draw_structure", "draw_world"]


def draw_world(
    ax,
    world: GridWorld,
    wall_color: str = "0.25",
    goal_color: str = "tab:green",
    show_grid: bool = True,
):
    """Walls (filled cells), thin walls (thick lines on borders) and goals ("G"), Fig. 3 style."""
    R, C = world.rows, world.cols
    img = np.ones((R, C, 3))
    img[world.wall] = _rgb(wall_color)
    img[world.goal] = _rgb(goal_color)
    ax.imshow(img, extent=(-0.5, C - 0.5, R - 0.5, -0.5), interpolation="nearest")
    if show_grid and max(R, C) <= 60:
        ax.set_xticks(np.arange(-0.5, C, 1), minor=True)
        ax.set_yticks(np.arange(-0.5, R, 1), minor=True)
        ax.grid(which="minor", color="0.85", linewidth=0.3)
        ax.tick_params(which="minor", length=0)
    segs = []
    rr, cc = np.nonzero(world.blocked[:, :, Action.E])
    segs += [((c + 0.5, r - 0.5), (c + 0.5, r + 0.5)) for r, c in zip(rr, cc)]
    rr, cc = np.nonzero(world.blocked[:, :, Action.S])
    segs += [((c - 0.5, r + 0.5), (c + 0.5, r + 0.5)) for r, c in zip(rr, cc)]
    if segs:
        from matplotlib.collections import LineCollection

        ax.add_collection(LineCollection(segs, colors="k", linewidths=1.5))
    ax.set_xlim(-0.5, C - 0.5)
    ax.set_ylim(R - 0.5, -0.5)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_aspect("equal")
    return ax


def _rgb(color):
    from matplotlib.colors import to_rgb

    return to_rgb(color)


def draw_policy(
    ax,
    world: GridWorld,
    policy_or_action_sets,
    title: str | None = None,
    color: str = "k",
    draw_map: bool = True,
    scale: float = 0.45,
):
    """Arrows on the grid for a policy (int[S], -1 = none) or action sets (bool[S, 4]; several = multi-arrows).

    Used for the optimal policy of Fig. 4 (double arrows where actions are equally good), the heuristics of
    Figs. 6-9 and Fig. 14.

    Args:
        ax: matplotlib Axes.
        world: the world to draw underneath (walls, goals).
        policy_or_action_sets: int[S] / int[rows, cols] policy or bool[S, 4] / bool[rows, cols, 4] action sets.
        title: optional axes title.
        color: arrow colour.
        draw_map: draw the world first.
        scale: arrow length in cells (arrows start at the cell centre, so two equally good actions form an L).
    """
    S = world.n_states
    p = np.asarray(policy_or_action_sets)
    if p.dtype == bool:
        sets = p.reshape(S, 4)
    else:
        pol = p.reshape(S).astype(np.int64)
        sets = np.zeros((S, 4), dtype=bool)
        ok = pol >= 0
        sets[np.flatnonzero(ok), pol[ok]] = True
    if draw_map:
        draw_world(ax, world)
    s_idx, a_idx = np.nonzero(sets)
    if s_idx.size:
        r, c = np.divmod(s_idx, world.cols)
        d = ACTION_DELTAS[a_idx]
        ax.quiver(
            c,
            r,
            d[:, 1] * scale,
            d[:, 0] * scale,
            angles="xy",
            scale_units="xy",
            scale=1,
            color=color,
            width=0.15 / max(world.rows, world.cols),
            headwidth=3.5,
            headlength=3.5,
            headaxislength=3.0,
        )
    if title:
        ax.set_title(title, fontsize=8)
    return ax


def draw_structure(ax, world: GridWorld, known: np.ndarray, title: str | None = None):
    """Structure from Exploration as in Fig. 5: black = visited (known) cells, white = never visited."""
    img = np.where(np.asarray(known).reshape(world.rows, world.cols), 0.0, 1.0)
    ax.imshow(
        img,
        cmap="gray",
        vmin=0,
        vmax=1,
        extent=(-0.5, world.cols - 0.5, world.rows - 0.5, -0.5),
        interpolation="nearest",
    )
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_aspect("equal")
    if title:
        ax.set_title(title, fontsize=8)
    return ax
