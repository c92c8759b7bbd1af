"""``haql-grid reproduce {6.2.1,6.2.2,6.2.3,all}``: the grid-world experiments of Bianchi et al. (2008), Sec. 6.2.

Runs every session (parallel, resumable, deterministic; see :mod:`.runner`), then writes per experiment
``<out>/<experiment>/{config.json, episode_stats.csv, ttest.csv, raw_sessions.npz, fig*.png, report.md}``
and ``<out>/report.md`` + ``<out>/config.json`` for the whole output directory.

Also runnable without the ``haql-grid`` entry point: ``python -m haql_core.experiments.reproduce_cli 6.2.1``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from haql_core.backend import add_backend_arguments, check_backend_arguments, report_failures
from haql_core.provenance import git_commit, versions
from haql_core.session import LearnerParams

from . import outputs, report, runner
from .protocols import DEFAULT_STEP_CAP, EXPERIMENTS, VARIANTS_6_2_3, experiment_specs

__all__ = ["add_subparser", "main", "run"]

HELP = "reproduce the grid-world experiments of Sec. 6.2 (Figs 10-18) with t-tests and a report"


def _int_at_least(name, low):
    """Argument type: an integer >= ``low``, else a one-line message naming the option."""

    def conv(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") from None
        if v < low:
            raise argparse.ArgumentTypeError(f"{name} must be >= {low}, got {v}")
        return v

    return conv


def _variants(text):
    if text.strip().lower() in ("", "none"):
        return ()
    names = tuple(v.strip() for v in text.split(",") if v.strip())
    for v in names:
        if v not in VARIANTS_6_2_3:
            raise argparse.ArgumentTypeError(
                f"unknown 6.2.3 variant {v!r}; choose from {', '.join(VARIANTS_6_2_3)} or none"
            )
    return names


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("experiment", choices=[*EXPERIMENTS, "all"], help="which experiment of Sec. 6.2")
    p.add_argument(
        "--sessions",
        type=_int_at_least("--sessions", 1),
        default=30,
        help="sessions per configuration and algorithm (paper: 30; 6.2.1 runs 9 configurations)",
    )
    p.add_argument(
        "--episodes",
        type=_int_at_least("--episodes", 1),
        default=None,
        help="episodes per session (default: 1000 for 6.2.1 and 6.2.2, 10000 for 6.2.3)",
    )
    p.add_argument(
        "--workers", type=_int_at_least("--workers", 0), default=0, help="worker processes (default 0 = all cores)"
    )
    p.add_argument("--out", type=Path, default=Path("results"), help="results directory (default: results/)")
    p.add_argument("--seed", type=_int_at_least("--seed", 0), default=0, help="root seed (default 0)")
    p.add_argument(
        "--max-steps",
        "--step-cap",
        dest="step_cap",
        type=_int_at_least("--max-steps", 0),
        default=DEFAULT_STEP_CAP,
        help=f"per-episode step cap, reported as truncation (default {DEFAULT_STEP_CAP:,}; 0 = none; "
        "--step-cap is the older spelling)",
    )
    p.add_argument("--eta", type=float, default=1.0, help="eta of Eq. (11) (paper: 1, Eq. (12))")
    p.add_argument(
        "--heuristic-update",
        choices=["once", "every_step"],
        default="once",
        help="'once' (paper, Sec. 6.2) or 'every_step' (Table II's 'update H')",
    )
    p.add_argument(
        "--acceleration-episode",
        type=_int_at_least("--acceleration-episode", 1),
        default=10,
        help="6.2.1/6.2.2: first episode using the heuristic (paper: 10)",
    )
    p.add_argument(
        "--move-episode",
        type=_int_at_least("--move-episode", 1),
        default=5000,
        help="6.2.3: the goal moves at the start of this episode, HAQL builds H at its end (paper: 5000)",
    )
    p.add_argument(
        "--variants",
        type=_variants,
        default=tuple(VARIANTS_6_2_3),
        help=f"6.2.3 HAQL variants run next to the paper's setting, comma-separated from "
        f"{','.join(VARIANTS_6_2_3)} or 'none' (default: all)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_backend_arguments(p)


def add_subparser(subparsers) -> argparse.ArgumentParser:
    """Add the ``reproduce`` sub-command to ``haql-grid``'s sub-parsers."""
    p = subparsers.add_parser("reproduce", help=HELP, description=HELP)
    _add_arguments(p)
    p.set_defaults(func=run)
    return p


def _command_line(args: argparse.Namespace) -> str:
    """The ``haql-grid reproduce`` command equivalent to ``args`` (options that differ from the defaults)."""
    p = argparse.ArgumentParser()
    _add_arguments(p)
    defaults = vars(p.parse_args([args.experiment]))
    parts = ["haql-grid", "reproduce", args.experiment]
    for action in p._actions:
        name = action.dest
        if not action.option_strings or name in ("help", "no_progress") or name not in vars(args):
            continue
        value = getattr(args, name)
        if value == defaults[name]:
            continue
        if name == "variants":
            value = ",".join(value) or "none"
        parts += [action.option_strings[0], str(value)]
    return " ".join(parts)


def _jsonable(x):
    if isinstance(x, Path):
        return str(x)
    if isinstance(x, tuple):
        return list(x)
    return x


def run(args: argparse.Namespace) -> int:
    """Run ``reproduce`` with parsed arguments; returns the exit code (2 for bad settings, 130 on Ctrl-C)."""
    names = list(EXPERIMENTS) if args.experiment == "all" else [args.experiment]
    bad_backend = check_backend_arguments(args)
    if bad_backend:
        print(f"error: {bad_backend}", file=sys.stderr)
        return 2
    if args.sessions < 2:
        print("error: --sessions must be >= 2 (the t-test needs two sessions per algorithm)", file=sys.stderr)
        return 2
    kwargs = {
        "sessions": args.sessions,
        "episodes": {n: args.episodes for n in names} if args.episodes else None,
        "step_cap": args.step_cap,
        "eta": args.eta,
        "heuristic_update": args.heuristic_update,
        "acceleration_episode": args.acceleration_episode,
        "move_episode": args.move_episode,
        "variants": args.variants,
    }
    try:
        specs = experiment_specs(names, **kwargs)
    except ValueError as exc:
        hint = " (6.2.3 needs --episodes > --move-episode)" if "heuristic is built" in str(exc) else ""
        print(f"error: {exc}{hint}", file=sys.stderr)
        return 2
    try:
        for spec in specs:
            for cfg in spec.configs:
                LearnerParams(**cfg.params)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"error: cannot create --out directory {out}: {exc.strerror}", file=sys.stderr)
        return 2
    tasks = runner.plan_tasks(specs, args.seed, out)
    try:
        runner.pending_tasks(tasks)
    except runner.ResultsMismatch as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    settings = {
        "command": _command_line(args),
        "args": {k: _jsonable(v) for k, v in vars(args).items() if k != "func"},
        "seed": args.seed,
        "step_cap": args.step_cap,
        "git_commit": git_commit(),
        "versions": versions(),
        "cpu_count": os.cpu_count(),
        "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    for spec in specs:
        d = out / spec.name
        d.mkdir(parents=True, exist_ok=True)
        exp_cfg = dict(
            settings,
            experiment=spec.name,
            sessions=spec.sessions,
            configurations=[
                {
                    "name": c.name,
                    "label": c.label,
                    "algorithms": list(c.algorithms),
                    "seed_index": c.seed_index,
                    "params": c.params,
                    "episodes": c.protocol.episodes,
                    "change_at": c.protocol.change_at,
                    "heuristic_after": c.protocol.heuristic_after,
                    "protocol_digest": c.protocol.digest(),
                }
                for c in spec.configs
            ],
        )
        (d / "config.json").write_text(json.dumps(exp_cfg, indent=2))
    workers = args.workers or os.cpu_count() or 1
    try:
        timing = runner.run_tasks(
            tasks,
            workers=workers,
            progress=not args.no_progress,
            backend=getattr(args, "backend", "local"),
            ray_address=getattr(args, "ray_address", None),
        )
    except runner.SessionsFailed as exc:
        report_failures("haql-grid reproduce", exc.failures)
        print(
            f"error: {len(exc.failures)} of {len(tasks)} sessions failed (named above); the others are stored in "
            f"{out}; rerun the same command to retry them",
            file=sys.stderr,
        )
        return 1
    except KeyboardInterrupt:
        done = len(tasks) - len(runner.pending_tasks(tasks))
        print(
            f"\ninterrupted: {done} of {len(tasks)} sessions are stored in {out}; rerun the same command to continue",
            file=sys.stderr,
        )
        return 130
    timing["workers"] = int(timing.get("ray_cpus", workers))  # Ray: the CPUs that took tasks
    settings["timing"] = timing
    (out / "config.json").write_text(json.dumps(settings, indent=2))
    t0 = time.perf_counter()
    for spec in specs:
        d = out / spec.name
        data = runner.load_sessions(spec, out)
        measured = outputs.make_outputs(spec, data, d)
        section = {
            "6.2.1": report.section_unknown_env,
            "6.2.2": report.section_modified_env,
            "6.2.3": report.section_goal_repositioning,
        }[spec.name](measured, args.step_cap)
        cpu = sum(float(data[c][a]["seconds"].sum()) for c in data for a in data[c])
        section += f"\nSum of the session run times (CPU seconds in the workers): {cpu:.0f} s.\n"
        (d / "report.md").write_text(section.replace("](" + spec.name + "/", "]("))
        (d / "report_section.md").write_text(section)
    timing["analysis_seconds"] = time.perf_counter() - t0
    history = out / "runs.jsonl"  # one line per invocation, so the report keeps the time of the run that ran
    with open(history, "a") as f:
        f.write(json.dumps({"started_utc": settings["started_utc"], "command": settings["command"], **timing}) + "\n")
    timing["history"] = [json.loads(line) for line in history.read_text().splitlines() if line.strip()]
    _compose_report(out, settings, timing)
    (out / "config.json").write_text(json.dumps(settings, indent=2))
    steps_per_s = timing["steps"] / max(timing["seconds"], 1e-9)
    print(
        f"{timing['ran']} sessions run ({timing['skipped']} reused) in {timing['seconds']:.1f} s, "
        f"{timing['steps'] / 1e6:.0f} M steps ({steps_per_s / 1e6:.1f} M steps/s on {workers} workers); "
        f"analysis {timing['analysis_seconds']:.1f} s; report: {out / 'report.md'}"
    )
    return 0


def _compose_report(out: Path, settings: dict, timing: dict) -> None:
    """``<out>/report.md`` from every experiment section present in ``out`` (earlier runs included)."""
    tmp = out / ".report_head.md"
    report.write_report(tmp, {}, settings, timing)
    head = tmp.read_text()
    tmp.unlink()
    cut = head.index("## Differences from the paper")
    body = [
        (out / n / "report_section.md").read_text() for n in EXPERIMENTS if (out / n / "report_section.md").exists()
    ]
    (out / "report.md").write_text(head[:cut] + "\n".join(body) + "\n" + head[cut:])


def main(argv=None) -> int:
    """Stand-alone entry: ``python -m haql_core.experiments.reproduce_cli 6.2.1 --sessions 5``."""
    p = argparse.ArgumentParser(prog="haql-grid reproduce", description=HELP)
    _add_arguments(p)
    return run(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
