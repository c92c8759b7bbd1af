"""Figures of the robot experiment (Bianchi et al. (2008), Figs 21-24), drawn from :class:`RunData` only."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from haql_core.robot import ARENA_SIZE, GOAL_REGION
from haql_core.stats import describe

from .metrics import RunData, steps_matrix

__all__ = ["fig21_visits_sketch", "fig22_heuristic", "fig23_learning_curve", "fig24_paths"]

_NAMES = {"q": "Q-learning", "haql": "HAQL"}


def _extent(shape, data: RunData) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1) of a cell array of ``shape`` on the run's state grid (``data.grid``)."""
    cell, ox, oy = data.grid
    return (ox, ox + shape[1] * cell, oy, oy + shape[0] * cell)


def _arena_extent(data: RunData) -> tuple[float, float, float, float]:
    """The area a path figure shows: the run's map, else its state grid, else the paper's arena."""
    if data.walls is not None:
        occ, res, (ox, oy) = data.walls
        return (ox, ox + occ.shape[1] * res, oy, oy + occ.shape[0] * res)
    arrays = [*data.visits.values(), *(h[0] for h in data.heuristics.values())]
    if arrays:
        return _extent(arrays[0].shape, data)
    return (0.0, ARENA_SIZE, 0.0, ARENA_SIZE)


def _draw_walls(ax, data: RunData) -> None:
    if data.walls is None:
        return
    occ, res, (ox, oy) = data.walls
    img = np.ma.masked_where(~occ, occ.astype(float))
    ax.imshow(
        img,
        origin="lower",
        cmap="Reds",
        vmin=0,
        vmax=1.5,
        alpha=0.8,
        interpolation="nearest",
        extent=(ox, ox + occ.shape[1] * res, oy, oy + occ.shape[0] * res),
        zorder=1,
    )


def _goal_patch(data: RunData):
    """The run's goal region (``data.settings["goal"]``, else the paper's) as a red rectangle."""
    x0, x1, y0, y1 = data.settings.get("goal", GOAL_REGION)
    return plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, color="red", lw=1.5)


def _first_key(d: dict, alg: str = "haql"):
    keys = sorted(k for k in d if k[0] == alg) or sorted(d)
    return keys[0] if keys else None


def fig21_visits_sketch(data: RunData, out: Path) -> Path | None:
    """Fig 21: visit counts (lighter = more) and the thresholded map sketch of one HAQL session."""
    key = _first_key(data.heuristics) or _first_key(data.visits)
    if key is None:
        return None
    visits = data.visits.get(key)
    sketch = data.heuristics[key][2] if key in data.heuristics else None
    fig, axes = plt.subplots(1, 2, figsize=(9, 4.2))
    if visits is not None:
        im = axes[0].imshow(np.log1p(visits), origin="lower", cmap="gray", extent=_extent(visits.shape, data))
        fig.colorbar(im, ax=axes[0], label="log(1 + visits)")
    axes[0].set_title("visits per cell (whole session)")
    if sketch is not None:
        axes[1].imshow(
            sketch.astype(float), origin="lower", cmap="gray_r", vmin=0, vmax=1, extent=_extent(sketch.shape, data)
        )
    axes[1].set_title("map sketch when the heuristic was built (black = in sketch)")
    for ax in axes:
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    fig.suptitle(f"Fig 21: Structure from Exploration, {_NAMES.get(key[0], key[0])} session {key[1]}")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def fig22_heuristic(data: RunData, out: Path) -> Path | None:
    """Fig 22: the backpropagated direction of every cell (arrows) over the sketch."""
    key = _first_key(data.heuristics)
    if key is None:
        return None
    direction, iteration, sketch = data.heuristics[key]
    ny, nx = direction.shape
    cell, ox, oy = data.grid
    xs, ys = np.meshgrid(ox + (np.arange(nx) + 0.5) * cell, oy + (np.arange(ny) + 0.5) * cell)
    ok = np.isfinite(direction)
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    ax.imshow(sketch.astype(float), origin="lower", cmap="Greys", vmin=0, vmax=3, extent=_extent(sketch.shape, data))
    _draw_walls(ax, data)
    ax.quiver(
        xs[ok],
        ys[ok],
        np.cos(direction[ok]),
        np.sin(direction[ok]),
        angles="xy",
        scale_units="xy",
        scale=1.5 / cell,
        width=0.004,
    )
    ax.add_patch(_goal_patch(data))
    x0, x1, y0, y1 = _extent(direction.shape, data)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_title(f"Fig 22: heuristic, session {key[1]} ({int(ok.sum())} cells; goal in red)")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def fig23_learning_curve(data: RunData, out: Path) -> Path | None:
    """Fig 23: mean steps to the goal per episode with 95 % confidence intervals, both algorithms."""
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    drawn = False
    for alg in data.algorithms():
        ids, m = steps_matrix(data.episodes, alg)
        if m.size == 0:
            continue
        d = describe(m, 0.95)
        ep = np.arange(1, m.shape[1] + 1)
        ax.plot(ep, d.mean, marker="o", label=f"{_NAMES.get(alg, alg)} (n = {len(ids)})")
        ax.fill_between(ep, np.maximum(d.ci_low, 1), d.ci_high, alpha=0.2)
        drawn = True
    if not drawn:
        plt.close(fig)
        return None
    ax.set_yscale("log")
    ax.set_xlabel("episode")
    ax.set_ylabel("steps to reach the goal")
    ax.set_title("Fig 23: learning curves (mean, 95 % CI of the mean)")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def fig24_paths(data: RunData, out: Path, episode: int = 5) -> Path | None:
    """Fig 24: episode-``episode`` paths of both algorithms, ground truth, localization estimate and the optimum."""
    algs = [a for a in data.algorithms() if any(k[0] == a and k[2] == episode for k in data.paths)]
    if not algs:
        return None
    fig, axes = plt.subplots(len(algs), 1, figsize=(5.2, 5.0 * len(algs)), squeeze=False)
    for ax, alg in zip(axes[:, 0], algs):
        key = min(k for k in data.paths if k[0] == alg and k[2] == episode)
        p = data.paths[key]
        _draw_walls(ax, data)
        ax.plot(p[:, 3], p[:, 4], lw=0.7, color="k", label="ground truth")
        ax.plot(p[:, 0], p[:, 1], lw=0.7, color="tab:blue", alpha=0.7, label="MCL estimate")
        opt = data.optimal_paths.get((int(key[1]), episode))
        if opt is not None:
            ax.plot(
                opt[:, 0],
                opt[:, 1],
                lw=1.4,
                color="tab:green",
                ls="--",
                label=f"optimal, noise-free ({len(opt) - 1} actions)",
            )
        ax.plot(p[0, 3], p[0, 4], "go", label="start")
        ax.add_patch(_goal_patch(data))
        x0, x1, y0, y1 = _arena_extent(data)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.set_title(f"{_NAMES.get(alg, alg)}, session {key[1]}, episode {episode}: {len(p) - 1} steps")
        ax.legend(loc="lower right", fontsize=8)
    fig.suptitle(f"Fig 24: episode-{episode} paths")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
