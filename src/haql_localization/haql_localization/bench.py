"""``haql-mcl-bench``: speed and accuracy benchmark of the MCL core against the simulator.

Accuracy: a random walk of ``--steps`` macro-actions in the simulator's default arena, the filter started
from global localization (``max_particles`` uniform over free space); prints the convergence step and the
median position / heading error against ground truth after convergence, and draws the error curve with
the particle count on a second axis (``error_curve.png``).

Speed: sensor updates per second (motion + 8-beam sensor model + resampling + estimate) on a recorded
tracking sequence, at a fixed 10,000 particles (``min_particles = max_particles``) and with KLD-sampling
once converged. Both wall-clock and process CPU time are reported (the CPU figure is less sensitive to
other processes on a shared machine).

Global starts (``--starts N``): N fresh filters, each from global localization at a random reset pose followed
by ``--start-actions`` random actions (keyed by the sensor stamps, as the node runs); prints after how many
actions the error stays below 0.3 m for good, how many starts never get there, the fraction of steps with a
wrong estimate and the tracking error once converged. This is the figure behind ``sigma_hit``'s default
(compare with ``--set sigma_hit=0.15``).

Outputs in ``--out``: ``config.json`` (arguments, configs, versions), ``steps.csv`` (one row per action),
``error_curve.png``.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from haql_core.cli_errors import cli_main

__all__ = ["main", "run_accuracy", "run_global_starts", "run_speed"]

_CONV_POS = 0.3
_CONV_ANG = 0.3
_CONV_HOLD = 20


def _sim_geometry(sim):
    from .core import SonarGeometry

    return SonarGeometry(
        np.asarray(sim.sonar_mounts),
        float(sim.sonar_cone_width),
        float(sim.sonar_min_range),
        float(sim.sonar_max_range),
    )


def _errors(est, true) -> tuple[float, float]:
    pos = math.hypot(est.x - true.x, est.y - true.y)
    ang = abs(math.remainder(est.theta - true.theta, 2 * math.pi))
    return pos, ang


def convergence_step(
    pos_err: np.ndarray,
    ang_err: np.ndarray,
    pos_tol: float = _CONV_POS,
    ang_tol: float = _CONV_ANG,
    hold: int = _CONV_HOLD,
) -> int:
    """First step from which position and heading errors stay within tolerance for ``hold`` steps; -1 if never."""
    ok = (pos_err <= pos_tol) & (ang_err <= ang_tol)
    n = ok.size
    for k in range(n):
        if ok[k : k + hold].all() and (k + hold <= n or ok[k:].all()):
            return k
    return -1


def run_accuracy(steps: int, seed: int, mcl_config, sim_config=None, progress: bool = True) -> dict:
    """Random walk from global localization; returns per-step arrays and summary figures."""
    from haql_sim.core import SimConfig, Simulator
    from tqdm import tqdm

    from .core import MonteCarloLocalization

    ss_sim, ss_walk = np.random.SeedSequence(seed).spawn(2)
    sim_config = sim_config or SimConfig(seed=int(ss_sim.generate_state(1)[0] % (2**31 - 1)))
    walk_rng = np.random.default_rng(ss_walk)
    rows = []
    with Simulator(sim_config) as sim:
        mcl = MonteCarloLocalization(sim.map, _sim_geometry(sim), mcl_config)
        r = sim.reset()
        for step in tqdm(range(steps + 1), desc="random walk", disable=not progress, unit="action"):
            if step > 0:
                r = sim.execute(int(walk_rng.integers(0, 4)))
            t0 = time.perf_counter()
            est = mcl.update((r.odom_pose.x, r.odom_pose.y, r.odom_pose.theta), r.ranges)
            dt = time.perf_counter() - t0
            pos, ang = _errors(est, r.true_pose)
            rows.append(
                dict(
                    step=step,
                    action=r.action,
                    bumped=int(r.bumped),
                    true_x=r.true_pose.x,
                    true_y=r.true_pose.y,
                    true_theta=r.true_pose.theta,
                    est_x=est.x,
                    est_y=est.y,
                    est_theta=est.theta,
                    pos_err=pos,
                    ang_err=ang,
                    n_particles=est.n_particles,
                    converged=int(est.converged),
                    cluster_weight=est.cluster_weight,
                    update_s=dt,
                )
            )
    pos_err = np.array([r["pos_err"] for r in rows])
    ang_err = np.array([r["ang_err"] for r in rows])
    k = convergence_step(pos_err, ang_err)
    after = slice(k, None) if k >= 0 else slice(len(rows), None)
    summary = dict(
        convergence_step=k,
        median_pos_err=float(np.median(pos_err[after])) if k >= 0 else float("nan"),
        median_ang_err=float(np.median(ang_err[after])) if k >= 0 else float("nan"),
        p95_pos_err=float(np.percentile(pos_err[after], 95)) if k >= 0 else float("nan"),
        p95_ang_err=float(np.percentile(ang_err[after], 95)) if k >= 0 else float("nan"),
        max_pos_err_after=float(pos_err[after].max()) if k >= 0 else float("nan"),
        median_particles_after=float(np.median([r["n_particles"] for r in rows[after]])) if k >= 0 else float("nan"),
    )
    return dict(rows=rows, summary=summary, sim_config=dataclasses.asdict(sim_config))


def run_global_starts(n_starts: int, actions: int, seed: int, mcl_config, progress: bool = True) -> dict:
    """``n_starts`` global localizations at random poses of the default arena, ``actions`` random actions each.

    Returns the per-start step after which the position error stays <= 0.3 m (``actions`` = never), the
    fraction of all steps with a larger error, and the median / 95th percentile error of starts that converged
    within 20 actions, over their actions 20 and later.
    """
    from haql_sim.core import SimConfig, Simulator
    from tqdm import tqdm

    from .core import MonteCarloLocalization

    rng = np.random.default_rng(seed)
    settled, wrong, tracking = [], [], []
    with Simulator(SimConfig(seed=seed)) as sim:
        sim.reset()
        geometry = _sim_geometry(sim)
        for k in tqdm(range(n_starts), desc="global starts", disable=not progress, unit="start"):
            mcl = MonteCarloLocalization(sim.map, geometry, dataclasses.replace(mcl_config, seed=seed + k))
            r = sim.reset()
            err = np.empty(actions)
            for step in range(actions):
                est = mcl.update((r.odom_pose.x, r.odom_pose.y, r.odom_pose.theta), r.ranges, stamp_ns=r.time_ns)
                err[step] = math.hypot(est.x - r.true_pose.x, est.y - r.true_pose.y)
                r = sim.execute(int(rng.integers(0, 4)))
            bad = np.flatnonzero(err > _CONV_POS)
            settled.append(0 if bad.size == 0 else int(bad[-1]) + 1)
            wrong.append(float(np.mean(err > _CONV_POS)))
            if settled[-1] < 20:
                tracking.extend(err[20:].tolist())
    settled_a = np.asarray(settled)
    return dict(
        starts=n_starts,
        actions=actions,
        settled_step=settled,
        median_settled=float(np.median(settled_a)),
        p90_settled=float(np.percentile(settled_a, 90)),
        never=float(np.mean(settled_a >= actions - _CONV_HOLD)),
        wrong_steps=float(np.mean(wrong)),
        tracking_median=float(np.median(tracking)) if tracking else float("nan"),
        tracking_p95=float(np.percentile(tracking, 95)) if tracking else float("nan"),
    )


def _record(steps: int, seed: int):
    """Record ``steps`` random actions of the simulator: (odom, ranges, true pose) per step."""
    from haql_sim.core import SimConfig, Simulator

    rng = np.random.default_rng(seed + 1)
    out = []
    with Simulator(SimConfig(seed=seed)) as sim:
        geometry = _sim_geometry(sim)
        occ_map = sim.map
        r = sim.reset()
        for step in range(steps + 1):
            if step > 0:
                r = sim.execute(int(rng.integers(0, 4)))
            out.append(
                ((r.odom_pose.x, r.odom_pose.y, r.odom_pose.theta), np.asarray(r.ranges, dtype=np.float64), r.true_pose)
            )
    return occ_map, geometry, out


def run_speed(mcl_config, steps: int = 300, seed: int = 0, repeats: int = 3) -> dict:
    """Updates/s while tracking (initial pose = truth) on a recorded sequence; best of ``repeats``."""
    from .core import MonteCarloLocalization

    occ_map, geometry, seq = _record(steps, seed)
    best = None
    for _ in range(repeats):
        mcl = MonteCarloLocalization(occ_map, geometry, mcl_config)
        p0 = seq[0][2]
        mcl.set_initial_pose(p0.x, p0.y, p0.theta, np.diag([0.01, 0.01, 0.003]))
        for odom, ranges, _ in seq[:10]:  # warm-up (compilation, KLD settling)
            mcl.update(odom, ranges)
        counts, errs = [], []
        w0, c0 = time.perf_counter(), time.process_time()
        for odom, ranges, true in seq[10:]:
            est = mcl.update(odom, ranges)
            counts.append(est.n_particles)
            errs.append(_errors(est, true)[0])
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        n = len(seq) - 10
        res = dict(
            updates_per_s_wall=n / wall,
            updates_per_s_cpu=n / max(cpu, 1e-9),
            median_particles=float(np.median(counts)),
            median_pos_err=float(np.median(errs)),
            updates=n,
        )
        if best is None or res["updates_per_s_cpu"] > best["updates_per_s_cpu"]:
            best = res
    return best


def plot_error_curve(rows: list[dict], summary: dict, path: Path, title: str) -> None:
    """Error vs step (position and heading) with the particle count on a second axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    step = np.array([r["step"] for r in rows])
    fig, ax = plt.subplots(figsize=(9, 4.5))
    ax.plot(step, [r["pos_err"] for r in rows], color="tab:blue", lw=1.0, label="position error (m)")
    ax.plot(step, [r["ang_err"] for r in rows], color="tab:orange", lw=1.0, label="heading error (rad)")
    ax.axhline(0.1, color="gray", ls=":", lw=0.8)
    if summary["convergence_step"] >= 0:
        ax.axvline(summary["convergence_step"], color="tab:green", ls="--", lw=0.8, label="converged")
    ax.set_yscale("log")
    ax.set_xlabel("action (step)")
    ax.set_ylabel("error vs ground truth")
    ax2 = ax.twinx()
    ax2.plot(step, [r["n_particles"] for r in rows], color="tab:red", lw=1.0, alpha=0.6, label="particles")
    ax2.set_yscale("log")
    ax2.set_ylabel("particles (KLD-sampling)")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper right", fontsize=8)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _versions() -> dict:
    from haql_core.provenance import git_commit, versions

    return {**versions(("numpy", "numba")), "git_commit": git_commit()}


@cli_main("haql-mcl-bench")
def main(argv=None) -> int:
    """Entry point of ``haql-mcl-bench``."""
    from .core import LocalizationError, MclConfig

    ap = argparse.ArgumentParser(prog="haql-mcl-bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=1000, help="actions of the accuracy random walk (default 1000)")
    ap.add_argument("--seed", type=int, default=0, help="root seed (simulator, walk, filter)")
    ap.add_argument("--speed-steps", type=int, default=300, help="updates timed per speed run (default 300)")
    ap.add_argument("--skip-accuracy", action="store_true", help="only the speed figures")
    ap.add_argument("--skip-speed", action="store_true", help="only the accuracy run")
    ap.add_argument("--sensor-model", choices=("beam", "likelihood_field"), default="beam")
    ap.add_argument("--starts", type=int, default=0, help="global-start runs (0 = skip; README uses 80)")
    ap.add_argument("--start-actions", type=int, default=150, help="random actions per global start (default 150)")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override an MclConfig field, e.g. sigma_hit=0.15 (repeatable)",
    )
    ap.add_argument("--out", type=Path, default=Path("results/mcl_bench"), help="output directory")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    if args.steps < 1 or args.speed_steps < 20:
        print("haql-mcl-bench: error: --steps must be >= 1 and --speed-steps >= 20", file=sys.stderr)
        return 2
    fields = MclConfig.describe()
    overrides = {}
    for item in args.set:
        name, sep, value = item.partition("=")
        if not sep or name not in fields or name == "seed":
            print(
                f"haql-mcl-bench: error: --set {item!r}: expected FIELD=VALUE with an MclConfig field other than seed",
                file=sys.stderr,
            )
            return 2
        try:
            overrides[name] = type(fields[name]["default"])(value)
        except ValueError:
            print(
                f"haql-mcl-bench: error: --set {item!r}: not a {type(fields[name]['default']).__name__}",
                file=sys.stderr,
            )
            return 2
    try:
        base = MclConfig(**{"seed": args.seed, "sensor_model": args.sensor_model, **overrides})
    except LocalizationError as exc:
        print(f"haql-mcl-bench: error: {exc}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    report = dict(
        args={k: str(v) for k, v in vars(args).items()},
        mcl_config=dataclasses.asdict(base),
        versions=_versions(),
        date_utc=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    )
    if not args.skip_speed:
        fixed = dataclasses.replace(base, min_particles=base.max_particles)
        s_fixed = run_speed(fixed, args.speed_steps, args.seed)
        s_kld = run_speed(base, args.speed_steps, args.seed)
        report["speed_fixed_10000"] = s_fixed
        report["speed_kld"] = s_kld
        print(
            f"speed, fixed {fixed.max_particles} particles: {s_fixed['updates_per_s_wall']:.0f} updates/s wall, "
            f"{s_fixed['updates_per_s_cpu']:.0f} updates/s CPU (target >= 600)"
        )
        print(
            f"speed, KLD converged ({s_kld['median_particles']:.0f} particles median): "
            f"{s_kld['updates_per_s_wall']:.0f} updates/s wall, {s_kld['updates_per_s_cpu']:.0f} updates/s CPU "
            f"= {s_kld['updates_per_s_cpu'] / s_fixed['updates_per_s_cpu']:.1f}x fixed (target >= 5x)"
        )
    if not args.skip_accuracy:
        acc = run_accuracy(args.steps, args.seed, base, progress=not args.no_progress)
        s = acc["summary"]
        report["accuracy"] = s
        report["sim_config"] = acc["sim_config"]
        with open(args.out / "steps.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(acc["rows"][0]))
            w.writeheader()
            w.writerows(acc["rows"])
        title = (
            f"MCL from global localization, {args.steps}-action random walk, default arena, seed {args.seed}: "
            f"converged at step {s['convergence_step']}, median {s['median_pos_err']:.3f} m / "
            f"{s['median_ang_err']:.3f} rad"
        )
        plot_error_curve(acc["rows"], s, args.out / "error_curve.png", title)
        print(
            f"accuracy ({args.steps} actions from global localization, seed {args.seed}): converged at step "
            f"{s['convergence_step']} (error <= {_CONV_POS} m / {_CONV_ANG} rad for {_CONV_HOLD} steps); after "
            f"that median error {s['median_pos_err']:.3f} m, {s['median_ang_err']:.3f} rad (targets <= 0.10); "
            f"95th pct {s['p95_pos_err']:.3f} m, {s['p95_ang_err']:.3f} rad; "
            f"median particles {s['median_particles_after']:.0f}"
        )
        print(f"wrote {args.out / 'steps.csv'} and {args.out / 'error_curve.png'}")
    if args.starts > 0:
        g = run_global_starts(args.starts, args.start_actions, args.seed, base, progress=not args.no_progress)
        report["global_starts"] = g
        print(
            f"global starts ({g['starts']} x {g['actions']} actions, sigma_hit {base.sigma_hit}): error <= "
            f"{_CONV_POS} m for good after {g['median_settled']:.0f} actions median, {g['p90_settled']:.0f} p90; "
            f"never: {100 * g['never']:.1f} % of starts; wrong estimate in {100 * g['wrong_steps']:.1f} % of steps; "
            f"tracking error {g['tracking_median']:.3f} m median, {g['tracking_p95']:.3f} m p95"
        )
    (args.out / "config.json").write_text(json.dumps(report, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
