"""Figures of Bianchi et al. (2008), Sec. 6.2 (Figs 10-18), drawn only from stored results.

Style of the paper: number of steps to reach the goal vs episode on a logarithmic y axis with error bars,
and |T| of the per-episode Student's t-test vs episode with horizontal significance-bound lines.
Error bars are the 95 % confidence interval of the mean over sessions (t distribution; the standard
deviation of Q-learning's skewed step counts exceeds the mean and is unreadable on a log axis -- it is in
``episode_stats.csv``); captions state the number of sessions and the test.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from haql_core import stats
from haql_core.gridworld import GridWorld

COLORS = {"q": "tab:blue", "haql": "tab:red"}
NAMES = {"q": "Q-learning", "haql": "HAQL"}
VARIANT_COLORS = ["tab:red", "tab:green", "tab:purple", "tab:orange", "tab:brown"]


def _error_episodes(n: int, first: int = 1, count: int = 40) -> np.ndarray:
    """About ``count`` log-spaced 0-based episode indices (error bars on every episode would be unreadable)."""
    idx = np.unique(np.geomspace(first, n, count).astype(int)) - 1
    return idx[(idx >= 0) & (idx < n)]


def plot_steps(ax, curves, *, x0: int = 1, logx: bool = True, error_count: int = 40) -> None:
    """Mean steps per episode (line) with 95 % CI error bars at log-spaced episodes.

    Args:
        ax: matplotlib axes.
        curves: list of (label, color, steps array (sessions, episodes)).
        x0: episode number of the first column.
        logx: logarithmic x axis too ("monolog" vs log-log).
        error_count: number of episodes that get an error bar.
    """
    for label, color, x in curves:
        d = stats.describe(x)
        ep = np.arange(x0, x0 + x.shape[1])
        ax.plot(ep, d.mean, color=color, lw=1.0, label=f"{label} (n = {d.n})")
        i = (
            _error_episodes(x.shape[1], 1, error_count)
            if logx
            else np.linspace(0, x.shape[1] - 1, error_count).astype(int)
        )
        lo = np.maximum(d.ci_low[i], 1.0)
        ax.errorbar(
            ep[i],
            d.mean[i],
            yerr=[d.mean[i] - lo, d.ci_high[i] - d.mean[i]],
            fmt="none",
            ecolor=color,
            elinewidth=0.7,
            capsize=2,
        )
    ax.set_yscale("log")
    if logx:
        ax.set_xscale("log")
    ax.set_xlabel("episode")
    ax.set_ylabel("steps to reach the goal")
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=8)


def plot_abs_t(ax, curves, df: int, levels=(0.05, 0.01, 0.0001), *, x0: int = 1, logx: bool = False) -> None:
    """|T| per episode with horizontal bound lines for the given significance levels."""
    for label, color, t in curves:
        ep = np.arange(x0, x0 + t.size)
        ax.plot(ep, np.abs(np.where(np.isfinite(t), t, np.nan)), color=color, lw=0.8, label=label)
        inf = ~np.isfinite(t)
        if inf.any():
            ax.plot(ep[inf], np.full(inf.sum(), ax.get_ylim()[1]), "^", color=color, ms=3)
    for lev, ls in zip(levels, ["--", "-.", ":"]):
        b = stats.significance_bound(lev, df)
        ax.axhline(b, color="k", ls=ls, lw=0.9, label=f"{100 * lev:g}% significance bound (|T| = {b:.2f})")
    if logx:
        ax.set_xscale("log")
    ax.set_xlabel("episode")
    ax.set_ylabel("|T|")
    ax.grid(True, alpha=0.25)
    ax.legend(fontsize=8)


def draw_map(ax, world: GridWorld, title: str = "") -> None:
    """Walls black, free cells white, goal red (row 0 on top, as in the ASCII files)."""
    img = np.ones((world.rows, world.cols, 3))
    img[world.wall] = 0.0
    img[world.goal] = (0.85, 0.1, 0.1)
    ax.imshow(img, interpolation="nearest")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=9)


def draw_policy_on(ax, world: GridWorld, policy: np.ndarray, title: str = "") -> None:
    """The world with one arrow per state of ``policy`` (int8[S], -1 = none), via haql_core.plotting."""
    from haql_core.plotting import draw_policy

    draw_policy(ax, world, policy, title=title or None)
    ax.title.set_fontsize(9)


def save(fig, path: Path) -> None:
    """Save and close."""
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def fig_maps(worlds, titles, path: Path, ncols: int = 3, suptitle: str = "") -> None:
    """Grid of maps (Fig 10: the nine room configurations; Fig 13: before/after)."""
    n = len(worlds)
    nrows = (n + ncols - 1) // ncols
    fig, axs = plt.subplots(nrows, ncols, figsize=(3.2 * ncols, 3.3 * nrows), squeeze=False)
    for ax in axs.flat[n:]:
        ax.axis("off")
    for ax, w, t in zip(axs.flat, worlds, titles):
        draw_map(ax, w, t)
    if suptitle:
        fig.suptitle(suptitle, fontsize=10)
    save(fig, path)


def fig_learning(q, haql, path: Path, title: str, *, zoom: tuple[int, int] | None = None, extra=()) -> None:
    """Steps vs episode, log-log on top and (optionally) a linear-x zoom below, as in Figs 11, 15, 17."""
    curves = [(NAMES["q"], COLORS["q"], q), (NAMES["haql"], COLORS["haql"], haql), *extra]
    rows = 2 if zoom else 1
    fig, axs = plt.subplots(rows, 1, figsize=(8, 4.2 * rows), squeeze=False)
    plot_steps(axs[0, 0], curves)
    axs[0, 0].set_title(title, fontsize=10)
    if zoom:
        a, b = zoom
        plot_steps(
            axs[1, 0],
            [(lb, c, x[:, a - 1 : b]) for lb, c, x in curves],
            x0=a,
            logx=False,
            error_count=min(60, b - a + 1),
        )
        axs[1, 0].set_title(f"episodes {a}-{b}", fontsize=9)
    save(fig, path)


def fig_ttest(t_curves, df: int, path: Path, title: str, *, levels=(0.05, 0.01, 0.0001), logx: bool = False) -> None:
    """|T| vs episode with significance bounds, as in Figs 12, 16, 18."""
    fig, ax = plt.subplots(figsize=(8, 4.2))
    plot_abs_t(ax, t_curves, df, levels, logx=logx)
    ax.set_title(title, fontsize=10)
    save(fig, path)


def fig_policies(panels, path: Path) -> None:
    """Side-by-side policies (Fig 14).

    Args:
        panels: list of (world, policy, title) or (world, policy, title, highlight), where ``highlight`` is a
            bool[S] of cells shaded orange under the arrows (e.g. where the heuristic is wrong after the change).
        path: PNG file.
    """
    fig, axs = plt.subplots(1, len(panels), figsize=(6.5 * len(panels), 6.8), squeeze=False)
    for ax, panel in zip(axs.flat, panels):
        w, pol, t = panel[:3]
        draw_policy_on(ax, w, pol, t)
        if len(panel) > 3 and panel[3] is not None and np.any(panel[3]):
            mask = np.asarray(panel[3], dtype=bool).reshape(w.rows, w.cols)
            rgba = np.zeros((w.rows, w.cols, 4))
            rgba[mask] = (1.0, 0.55, 0.0, 0.45)
            ax.imshow(rgba, extent=(-0.5, w.cols - 0.5, w.rows - 0.5, -0.5), interpolation="nearest")
    save(fig, path)
