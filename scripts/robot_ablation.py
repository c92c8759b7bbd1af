"""Ablation of the robot heuristic and the near-wall stop (issue 12), same seeds as ``haql-robot reproduce``.

HAQL session k of ``haql-robot reproduce --seed S`` is run up to the end of episode 4 (the heuristic is built
there) once per ``translation_stop`` rule and checkpointed with the simulator's random streams; each variant of
the heuristic (connectivity, tie-break, eta) then continues from that checkpoint, so every variant sees exactly
the episodes 1-4 and the start poses of the full run (``run_session(resume=True)`` rebuilds pi^H with the
variant's settings). The default variant is checked against the reproduction's own HAQL sessions when
``--compare DIR`` is given.

    ./haql exec python scripts/robot_ablation.py --sessions 30 --workers 2 --out results/robot_ablation \
        --compare results/robot

Writes ``ablation.csv`` (variant, session, episode, steps, start pose, V*, T*) and ``ablation.md`` (episodes
5-9 per variant: mean, max, episodes > 300, mean / T*).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import shutil
import sys
import tempfile
import time
from dataclasses import replace
from multiprocessing import get_context
from pathlib import Path

import numpy as np
from haql_learner.core.session import robot_session_seeds
from haql_learner.core.simulated import make_environment
from haql_learner.core.learner import LearnerConfig
from haql_learner.core.metrics import RunData, optimum_rows
from haql_learner.core.optimum import add_optimum
from haql_learner.core.session import run_session

# (name, translation_stop, heuristic_connectivity, heuristic_tie_break, eta)
VARIANTS = [
    ("4-connected, order, contact (the paper's heuristic, the old defaults)", "contact", 4, "order", 5.0),
    ("4-connected, wall, contact", "contact", 4, "wall", 5.0),
    ("8-connected, order, contact", "contact", 8, "order", 5.0),
    ("8-connected, wall, contact (default)", "contact", 8, "wall", 5.0),
    ("8-connected, wall, contact, eta 1", "contact", 8, "wall", 1.0),
    ("8-connected, wall, contact, eta 20", "contact", 8, "wall", 20.0),
    ("4-connected, order, turnable", "turnable", 4, "order", 5.0),
    ("4-connected, wall, turnable", "turnable", 4, "wall", 5.0),
    ("8-connected, order, turnable", "turnable", 8, "order", 5.0),
    ("8-connected, wall, turnable", "turnable", 8, "wall", 5.0),
    ("8-connected, wall, turnable, eta 1", "turnable", 8, "wall", 1.0),
    ("8-connected, wall, turnable, eta 20", "turnable", 8, "wall", 20.0),
]
DEFAULT = "8-connected, wall, contact (default)"


def run_task(task: dict) -> list[dict]:
    """One session and one stop rule: episodes 1-4 once, then every variant of that rule from the checkpoint."""
    k, seed, rule, particles = task["session"], task["seed"], task["rule"], task["particles"]
    lss, sim_seed, mcl_seed = robot_session_seeds(seed, k)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        prefix = Path(tmp) / "prefix.npz"
        base = LearnerConfig(algorithm="haql", episodes=task["acceleration_episode"] - 1)
        env = make_environment("sim", sim_seed, mcl_seed, particles, sim={"translation_stop": rule})
        try:
            run_session(env, base, np.random.default_rng(lss), session=k, record_paths=(), checkpoint=prefix)
        finally:
            env.close()
        for name, stop, conn, tie, eta in task["variants"]:
            if stop != rule:
                continue
            ck = Path(tmp) / "variant.npz"
            shutil.copy(prefix, ck)
            cfg = replace(
                base, episodes=task["episodes"], heuristic_connectivity=conn, heuristic_tie_break=tie, eta=eta
            )
            env = make_environment("sim", sim_seed, mcl_seed, particles, sim={"translation_stop": rule})
            try:
                res = run_session(
                    env, cfg, np.random.default_rng(lss), session=k, record_paths=(), checkpoint=ck, resume=True
                )
            finally:
                env.close()
            for e in res.episodes:
                rows.append(
                    {
                        "variant": name,
                        "translation_stop": rule,
                        "session": k,
                        "episode": e.episode,
                        "steps": e.steps,
                        "start_truth": list(e.start_truth),
                    }
                )
    return rows


def _table(rows: list[dict]) -> list[str]:
    out = [
        "| variant | HAQL mean, episodes 5-9 | per episode 5, 6, 7, 8, 9 | max | episodes > 300 | mean / T* |",
        "|---|---|---|---|---|---|",
    ]
    for name, *_ in VARIANTS:
        mine = [dict(r, algorithm="haql") for r in rows if r["variant"] == name]
        if not mine:
            continue
        opt = optimum_rows(mine)
        pooled = [r for r in opt if r.episode == 0]
        per = {r.episode: r.haql_mean for r in opt if r.episode}
        ep59 = [r for r in mine if 5 <= r["episode"] <= 9]
        steps = np.array([r["steps"] for r in ep59], dtype=float)
        ratio = f"{pooled[0].ratio:.2f}" if pooled else "n/a"
        out.append(
            f"| {name} | {steps.mean():.1f} | {', '.join(f'{per.get(e, math.nan):.0f}' for e in range(5, 10))}"
            f" | {int(steps.max())} | {int((steps > 300).sum())} | {ratio} |"
        )
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sessions", type=int, default=30)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--acceleration-episode", type=int, default=5)
    p.add_argument("--particles", type=int, default=10000)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default="results/robot_ablation")
    p.add_argument("--compare", default="", help="results directory of haql-robot reproduce with the same seed")
    p.add_argument("--variants", default="", help="comma-separated variant numbers (1-based, default all)")
    a = p.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    chosen = [VARIANTS[int(i) - 1] for i in a.variants.split(",") if i.strip()] if a.variants else VARIANTS
    rules = sorted({v[1] for v in chosen})
    tasks = [
        {
            "session": k,
            "seed": a.seed,
            "rule": r,
            "particles": a.particles,
            "episodes": a.episodes,
            "acceleration_episode": a.acceleration_episode,
            "variants": chosen,
        }
        for k in range(a.sessions)
        for r in rules
    ]
    from tqdm import tqdm

    t0 = time.perf_counter()
    rows: list[dict] = []
    with get_context("spawn").Pool(a.workers) as pool:
        for part in tqdm(pool.imap_unordered(run_task, tasks), total=len(tasks), unit="session", desc="ablation"):
            rows += part
    wall = time.perf_counter() - t0
    for rule in rules:  # V*, T* per stop rule (the kinematics differ)
        mine = [dict(r, algorithm="haql") for r in rows if r["translation_stop"] == rule]
        data = RunData(
            episodes=[dict(r, start_truth=tuple(r["start_truth"])) for r in mine], settings={"translation_stop": rule}
        )
        add_optimum(data)
        for r, m in zip([r for r in rows if r["translation_stop"] == rule], data.episodes, strict=True):
            r["optimal_steps"], r["epsilon_greedy_steps"] = m.get("optimal_steps"), m.get("epsilon_greedy_steps")
    rows.sort(key=lambda r: (r["variant"], r["session"], r["episode"]))
    with open(out / "ablation.csv", "w", newline="") as f:
        keys = [
            "variant",
            "translation_stop",
            "session",
            "episode",
            "steps",
            "start_x",
            "start_y",
            "start_theta",
            "optimal_steps",
            "epsilon_greedy_steps",
        ]
        w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({**r, **dict(zip(("start_x", "start_y", "start_theta"), r["start_truth"]))})
    lines = [
        f"# Robot heuristic ablation (issue 12): {a.sessions} HAQL sessions, seed {a.seed}, episodes 1-4 shared "
        "per stop rule",
        "",
        *_table(rows),
        "",
        f"{len(tasks)} session prefixes and {len(rows)} episodes in {wall:.0f} s on {a.workers} workers.",
    ]
    if a.compare:
        ref = {}
        for js in sorted((Path(a.compare) / "sessions").glob("haql_*.json")):
            doc = json.loads(js.read_text())
            ref[int(doc["session"])] = [int(e["steps"]) for e in doc["episodes"]]
        mine = {}
        for r in rows:
            if r["variant"] == DEFAULT:
                mine.setdefault(r["session"], {})[r["episode"]] = r["steps"]
        same = [k for k in mine if k in ref and [mine[k][e] for e in sorted(mine[k])] == ref[k]]
        lines += [
            "",
            f"Default variant against {a.compare}: {len(same)} of {len(mine)} sessions identical "
            f"episode for episode ({len([k for k in mine if k in ref])} compared).",
        ]
    (out / "ablation.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
