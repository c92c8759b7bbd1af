"""``haql-analyze``: Table III, Figs 21-24 and a markdown report from a results directory or an MCAP bag.

    haql-analyze results/robot              # in-process driver output
    haql-analyze bags/main.mcap --out results/main_report

The metrics are the pure functions of :mod:`haql_learner.core.metrics`; reading is :mod:`haql_learner.core.results`
(result directories) or :mod:`haql_learner.core.bag` (MCAP, ROS 2 profile). A truncated or foreign bag is a
one-line error with exit code 2.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

import numpy as np
from haql_core.cli_errors import cli_main

from ..core import figures
from ..core.metrics import PAPER, TEST_NAME, RunData, optimum_rows, steps_matrix, table_iii

__all__ = ["analyze_path", "load_any", "main", "write_report"]


def load_any(path: Path) -> RunData:
    """RunData from a results directory or an ``.mcap`` file.

    Raises:
        ValueError: unreadable input (the message names the file and the problem).
    """
    path = Path(path)
    if path.is_dir():
        if (path / "sessions").is_dir():
            from ..core.results import load_results

            return load_results(path)
        bags = sorted(path.glob("*.mcap"))
        if not bags:
            raise ValueError(f"{path}: neither a results directory (sessions/) nor a directory with .mcap bags")
        from ..core.bag import load_bag

        data = RunData(source=str(path))
        bad = []
        for b in bags:
            try:
                part = load_bag(b)
            except ValueError as exc:  # analyse the good bags, list the bad ones
                bad.append(str(exc))
                print(f"haql-analyze: warning: left out {exc}", file=sys.stderr)
                continue
            data.notes += part.notes
            data.walls = data.walls or part.walls
            data.episodes += part.episodes
            data.visits.update(part.visits)
            data.heuristics.update(part.heuristics)
            data.paths.update(part.paths)
        if len(bad) == len(bags):
            raise ValueError(f"{path}: no readable bag ({len(bad)} bad: {bad[0]})")
        data.notes += [f"left out {why}" for why in bad]
        return data
    if not path.exists():
        raise ValueError(f"{path}: no such file or directory")
    from ..core.bag import load_bag

    return load_bag(path)


def _fmt(v: float) -> str:
    return "n/a" if not math.isfinite(v) else f"{v:,.0f}"


def write_report(data: RunData, out_dir: Path) -> Path:
    """Write episodes.csv, the figures and report.md into ``out_dir``; return the report path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if not data.episodes:
        raise ValueError(f"{data.source}: no episodes found")
    keys = [
        "algorithm",
        "session",
        "episode",
        "steps",
        "reached_goal",
        "truncated",
        "heuristic_active",
        "ground_truth_in_goal",
        "total_reward",
        "wall_seconds",
        "start_x",
        "start_y",
        "start_theta",
        "optimal_steps",
        "epsilon_greedy_steps",
    ]
    with open(out_dir / "episodes.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        for e in sorted(data.episodes, key=lambda e: (e["algorithm"], e["session"], e["episode"])):
            start = dict(zip(("start_x", "start_y", "start_theta"), e.get("start_truth", ("", "", ""))))
            w.writerow({k: e.get(k, start.get(k, "")) for k in keys})
    figs = {
        "fig21": figures.fig21_visits_sketch(data, out_dir / "fig21_visits_sketch.png"),
        "fig22": figures.fig22_heuristic(data, out_dir / "fig22_heuristic.png"),
        "fig23": figures.fig23_learning_curve(data, out_dir / "fig23_learning_curve.png"),
        "fig24": figures.fig24_paths(data, out_dir / "fig24_paths.png"),
    }
    lines = [f"# Robot experiment (Bianchi et al. (2008), Sec. 6.3) — {data.source}", ""]
    lines += [f"> Note: {n}" for n in data.notes] + ([""] if data.notes else [])
    mats = {a: steps_matrix(data.episodes, a) for a in data.algorithms()}
    lines.append("## Steps to the goal per episode (mean over sessions)")
    lines.append("")
    for alg, (ids, m) in mats.items():
        if m.size:
            means = ", ".join(_fmt(v) for v in m.mean(axis=0))
            lines.append(f"- **{alg}** ({len(ids)} sessions): {means}")
    goal_rows = [e for e in data.episodes if "reached_goal" in e]
    if goal_rows:
        reached = sum(bool(e["reached_goal"]) for e in goal_rows)
        truth = sum(bool(e.get("ground_truth_in_goal")) for e in goal_rows if e["reached_goal"])
        trunc = sum(bool(e.get("truncated")) for e in goal_rows)
        lines += [
            "",
            f"Episodes that reached the goal (localization estimate): {reached} of {len(goal_rows)}; "
            f"ground truth inside the goal region at those ends: {truth} of {reached}; "
            f"cut by the step cap: {trunc}.",
        ]
    lines += ["", "## Table III (episodes 5–9)", ""]
    if "q" in mats and "haql" in mats and mats["q"][1].size and mats["haql"][1].size:
        rows = table_iii(mats["q"][1], mats["haql"][1])
        lines += [
            "| Episode | Q-learning (measured) | HAQL (measured) | \\|T\\| | p | paper Q | paper HAQL "
            "| paper \\|T\\| |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in rows:
            pq = PAPER["table_iii"].get(r.episode)
            paper = f"{pq[0]:,} ± {pq[1]:,} | {pq[2]} ± {pq[3]} | {pq[4]}" if pq else " | | "
            q_std = _fmt(r.q_std) if r.n_q > 1 else "n/a"  # a single session has no spread
            h_std = _fmt(r.haql_std) if r.n_haql > 1 else "n/a"
            t = f"{r.abs_t:.3f}" if math.isfinite(r.abs_t) else "n/a"
            p = f"{r.p_value:.2g}" if math.isfinite(r.p_value) else "n/a"
            lines.append(
                f"| {r.episode} | {_fmt(r.q_mean)} ± {q_std} | {_fmt(r.haql_mean)} ± {h_std} | {t} | {p} | {paper} |"
            )
        if rows:
            lines += [
                "",
                f"Test: {TEST_NAME}; n = {rows[0].n_q} Q-learning and {rows[0].n_haql} HAQL sessions "
                f'(paper: {PAPER["sessions"]} each; its "confidence level" column is the p-value, '
                "0.01–0.02 %).",
            ]
            if min(rows[0].n_q, rows[0].n_haql) < 2:
                lines.append(
                    "With a single session per algorithm there is no standard deviation and no t-test "
                    "(n/a); run more sessions for Table III."
                )
        if not rows:
            lines.append("Fewer than 5 episodes per session: no Table III rows.")
    else:
        lines.append("Table III needs both algorithms.")
    lines += _optimum_section(data)
    ex = []
    # The episode's own step count: a results path holds the start pose + one row per step, a bag path one row
    # per step (from LearningStep), so the path length alone is off by one for bags.
    steps_of = {(str(e["algorithm"]), int(e["session"]), int(e["episode"])): int(e["steps"]) for e in data.episodes}
    for alg in ("q", "haql"):
        ks = sorted(k for k in data.paths if k[0] == alg and k[2] == 5)
        if ks:
            n = steps_of.get((ks[0][0], int(ks[0][1]), int(ks[0][2])), len(data.paths[ks[0]]) - 1)
            ex.append(f"{alg}: {n} steps (session {ks[0][1]})")
    if ex:
        lines += [
            "",
            f"Episode-5 example paths (Fig 24): {'; '.join(ex)} — paper: Q-learning "
            f"{PAPER['example_path']['q']:,} vs HAQL {PAPER['example_path']['haql']} steps.",
        ]
        for alg in ("q", "haql"):
            ks = sorted(k for k in data.paths if k[0] == alg and k[2] == 5)
            if ks:
                p = data.paths[ks[0]]
                err = np.hypot(p[:, 0] - p[:, 3], p[:, 1] - p[:, 4])
                lines.append(
                    f"- {alg}: localization error along the path mean {err.mean():.3f} m, max {err.max():.3f} m"
                )
    lines += ["", "## Figures", ""]
    for name, p in figs.items():
        lines.append(f"- {name}: {p.name if p else 'not available (no data for it in this input)'}")
    report = out_dir / "report.md"
    report.write_text("\n".join(lines) + "\n")
    return report


def _optimum_section(data: RunData) -> list[str]:
    """HAQL against V* and T* (issue 12), when the rows carry them (:func:`haql_learner.core.optimum.add_optimum`)."""
    rows = optimum_rows(data.episodes, "haql")
    if not rows:
        return []
    st = data.settings
    lines = [
        "",
        "## HAQL against the optimum",
        "",
        "| Episode | n | V* | T* | HAQL mean | HAQL / T* | median steps / T* | HAQL max | episodes > 300 |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        name = str(r.episode) if r.episode else "pooled"
        lines.append(
            f"| {name} | {r.n} | {r.v_star:.1f} | {r.t_star:.1f} | {r.haql_mean:.1f} | {r.ratio:.2f} "
            f"| {r.median_ratio:.2f} | {r.haql_max:,} | {r.over_300} |"
        )
    lines += [
        "",
        "V*: fewest macro-actions from each episode's true start pose into the goal region over the "
        "simulator's noise-free kinematics (a search over the exact poses guided by a 0.05 m x 72-heading "
        "lattice, haql_sim.optimum); T*: expected actions of that optimal policy run ε-greedily "
        f"(ε = {float(st.get('epsilon', 0.1)):g}, lattice dynamic programming) — the best an ε-greedy learner "
        "can do with perfect localization. Simulator: translation_stop = "
        f"{st.get('translation_stop', 'contact (default)')}, map {st.get('map') or 'default arena'}.",
    ]
    return lines


def analyze_path(
    path: Path, out_dir: Path | None = None, optimum: bool = True, translation_stop: str | None = None
) -> Path:
    """Load ``path`` (results dir or bag) and write the report; default output ``<path>_report/``.

    With ``optimum`` the episodes 5-9 get V* and T* (:func:`haql_learner.core.optimum.add_optimum`).
    """
    path = Path(path)
    data = load_any(path)
    if translation_stop:
        data.settings["translation_stop"] = translation_stop
    if optimum:
        from ..core.optimum import add_optimum

        add_optimum(data, progress=sys.stderr.isatty())
    if out_dir is None:
        out_dir = path / "report" if path.is_dir() else path.with_name(path.stem + "_report")
    return write_report(data, out_dir)


@cli_main("haql-analyze")
def main(argv=None) -> int:
    """Console entry point ``haql-analyze``."""
    p = argparse.ArgumentParser(
        prog="haql-analyze",
        description="Table III and Figs 21-24 (Bianchi et al. "
        "(2008), Sec. 6.3) from a results directory or an MCAP bag.",
    )
    p.add_argument("input", help="results directory (haql-robot) or .mcap bag (or a directory of bags)")
    p.add_argument("--out", default=None, help="output directory (default: next to the input)")
    p.add_argument("--no-optimum", action="store_true", help="skip V*/T* (the optimum from each start pose)")
    p.add_argument(
        "--translation-stop",
        choices=("turnable", "contact"),
        default=None,
        help="the simulator's translation_stop for the optimum of a bag (default: the simulator's "
        "default; results directories record it)",
    )
    a = p.parse_args(argv)
    try:
        report = analyze_path(
            Path(a.input), Path(a.out) if a.out else None, optimum=not a.no_optimum, translation_stop=a.translation_stop
        )
    except ValueError as exc:
        print(f"haql-analyze: error: {exc}", file=sys.stderr)
        return 2
    print(f"report: {report}")
    print(f"figures: {report.parent}/fig2*.png")
    return 0


def entry() -> None:
    """``console_scripts`` wrapper: exit with :func:`main`'s code."""
    sys.exit(main())


if __name__ == "__main__":
    entry()
