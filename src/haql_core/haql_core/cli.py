"""``haql-grid``: learn, benchmark and the Sec. 6.1 figures from the command line (also ``python -m haql_core``).

Sub-commands:
    learn   -- independent sessions of q / haql / sarsa / hasarsa on a map; mean/std steps per episode (JSON).
    bench   -- env-steps/s of the compiled Q-learning and HAQL kernels (and the Python reference) on one core.
    fig61   -- the figures and numbers of Sec. 6.1 (Figs. 4-9).
    reproduce -- the experiments of Sec. 6.2 (from ``haql_core.experiments``, when installed).

User mistakes (bad maps, nonsense parameters) print one line ``haql-grid: error: ...`` and exit with code 2.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from .cli_errors import cli_main
from .gridworld import GridWorld, MapError, MapWarning, packaged_map
from .session import LearnerParams, run_learning

__all__ = ["build_parser", "load_world", "main"]

PROG = "haql-grid"


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line and exit code 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


class UserError(Exception):
    """A user mistake reported as one line with exit code 2."""


MAX_MAP_CELLS = 1_000_000
"""Largest grid map (rows x columns of the file) the CLI runs without ``--force``: 1000 x 1000 cells (the paper's
largest map is 55 x 55); a 5000 x 5000 map needs gigabytes and minutes per episode."""


def load_world(path, kind: str = "auto", force: bool = True) -> GridWorld:
    """Load a thick-wall map or a thin-wall maze; ``kind="auto"`` treats a file starting with ``+`` as a maze.

    Raises:
        UserError: the file is larger than :data:`MAX_MAP_CELLS` and ``force`` is False.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        text = ""  # GridWorld.load names the file and the problem
    if kind == "auto":
        kind = "maze" if text.lstrip("\ufeff \t\r\n")[:1] == "+" else "thick"
    lines = text.splitlines()
    cells = len(lines) * max((len(line) for line in lines), default=0)
    if kind == "maze":
        cells //= 2
    if cells > MAX_MAP_CELLS and not force:
        raise UserError(
            f"{path}: map of about {cells:,} cells is larger than the limit of {MAX_MAP_CELLS:,} "
            "(it would need gigabytes of memory); pass --force to run it anyway"
        )
    return GridWorld.load_maze(p) if kind == "maze" else GridWorld.load(p)


# ----------------------------------------------------------------------------- argument types
def _int_min(lo):
    def conv(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"must be >= {lo}, got {v}")
        return v

    return conv


def _float_in(lo=None, hi=None, lo_open=False, hi_open=False):
    def conv(text):
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not np.isfinite(v):
            raise argparse.ArgumentTypeError(f"must be finite, got {text}")
        if lo is not None and (v < lo or (lo_open and v == lo)):
            raise argparse.ArgumentTypeError(f"must be {'>' if lo_open else '>='} {lo}, got {v}")
        if hi is not None and (v > hi or (hi_open and v == hi)):
            raise argparse.ArgumentTypeError(f"must be {'<' if hi_open else '<='} {hi}, got {v}")
        return v

    return conv


def _add_learner_args(p):
    d = LearnerParams()
    p.add_argument(
        "--alpha",
        type=_float_in(0, 1, lo_open=True),
        default=d.alpha,
        help="learning rate α of Eq. (4), in (0, 1]",
    )
    p.add_argument(
        "--gamma",
        type=_float_in(0, 1, hi_open=True),
        default=d.gamma,
        help="discount γ, in [0, 1)",
    )
    p.add_argument(
        "--epsilon",
        type=_float_in(0, 1),
        default=d.epsilon,
        help="exploration rate ε in [0, 1]",
    )
    p.add_argument("--eta", type=_float_in(0), default=d.eta, help="η of Eq. (11) (1 = Eq. (12))")
    p.add_argument(
        "--goal-reward",
        type=_float_in(),
        default=d.goal_reward,
        help="reward entering a goal",
    )
    p.add_argument(
        "--step-reward",
        type=_float_in(),
        default=d.step_reward,
        help="reward of other steps",
    )
    p.add_argument(
        "--max-steps",
        type=_int_min(0),
        default=0,
        help="truncate episodes after this many steps (0 = never)",
    )
    p.add_argument(
        "--heuristic-update",
        choices=("once", "every_step"),
        default="once",
        help="H computed once (Sec. 6.2) or every step (Table II)",
    )


def _params(args) -> LearnerParams:
    return LearnerParams(
        alpha=args.alpha,
        gamma=args.gamma,
        epsilon=args.epsilon,
        eta=args.eta,
        goal_reward=args.goal_reward,
        step_reward=args.step_reward,
        max_steps_per_episode=args.max_steps,
        heuristic_update=args.heuristic_update,
    )


def build_parser() -> argparse.ArgumentParser:
    """The ``haql-grid`` argument parser (sub-commands learn, bench, fig61 and, if available, reproduce)."""
    parser = _Parser(
        prog=PROG,
        description="HAQL grid worlds (Bianchi et al. 2008): learn, bench, fig61.",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("learn", help="run learning sessions on a map and print steps per episode")
    p.add_argument(
        "--map",
        required=True,
        help="ASCII grid map (#/./G) or maze drawing (+-|, auto-detected); not a map_server yaml "
        "(the robot commands' --map)",
    )
    p.add_argument(
        "--map-kind",
        choices=("auto", "thick", "maze"),
        default="auto",
        help="map format",
    )
    p.add_argument(
        "--algorithm",
        "--algo",
        dest="algo",
        choices=("q", "haql", "sarsa", "hasarsa"),
        default="haql",
        help="learner (--algo is the older spelling)",
    )
    p.add_argument(
        "--sessions",
        type=_int_min(1),
        default=30,
        help="independent sessions (default 30)",
    )
    p.add_argument("--episodes", type=_int_min(0), default=100, help="episodes per session")
    p.add_argument(
        "--acceleration-episode",
        "--accel-episode",
        dest="accel_episode",
        type=_int_min(1),
        default=10,
        help="first episode using the heuristic (Sec. 6.2.1: 10; --accel-episode is the older spelling)",
    )
    p.add_argument(
        "--seed",
        type=_int_min(0),
        default=0,
        help="root seed; session i uses SeedSequence(seed).spawn(n)[i]",
    )
    _add_learner_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bar on stderr (default: only when stderr is a terminal)",
    )
    p.add_argument("--force", action="store_true", help=f"run maps larger than {MAX_MAP_CELLS:,} cells")
    p.set_defaults(func=cmd_learn)

    p = sub.add_parser("bench", help="env-steps/s of the compiled kernels on one core")
    p.add_argument("--map", default=None, help="map (default: the packaged 55x55 room with walls)")
    p.add_argument("--map-kind", choices=("auto", "thick", "maze"), default="auto")
    p.add_argument("--seconds", type=_float_in(0.05), default=1.0, help="measuring time per kernel")
    p.add_argument("--seed", type=_int_min(0), default=0)
    p.add_argument("--json", action="store_true")
    p.add_argument("--force", action="store_true", help=f"run maps larger than {MAX_MAP_CELLS:,} cells")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("fig61", help="figures and numbers of Sec. 6.1 (Figs. 4-9)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--map", default=None, help="map (default: the packaged 25x25 room with walls)")
    p.add_argument("--map-kind", choices=("auto", "thick", "maze"), default="auto")
    p.add_argument(
        "--structure-episodes",
        type=_int_min(1),
        default=100,
        help="Q-learning episodes before Fig. 5",
    )
    p.add_argument(
        "--panels",
        type=_int_min(1),
        default=24,
        help="iterations shown in Figs. 6-7 (paper: 24)",
    )
    p.add_argument("--seed", type=_int_min(0), default=0)
    p.add_argument("--force", action="store_true", help=f"run maps larger than {MAX_MAP_CELLS:,} cells")
    p.set_defaults(func=cmd_fig61)

    try:
        from .experiments import reproduce_cli
    except ImportError:  # the experiments package is optional while it is being written
        reproduce_cli = None
    if reproduce_cli is not None:
        reproduce_cli.add_subparser(sub)
    return parser


# ----------------------------------------------------------------------------- commands
def cmd_learn(args) -> int:
    """``haql-grid learn``."""
    world = load_world(args.map, args.map_kind, force=args.force)
    params = _params(args)
    res = run_learning(
        world,
        args.algo,
        params,
        args.sessions,
        args.episodes,
        args.accel_episode,
        args.seed,
        progress=sys.stderr.isatty() if args.progress is None else args.progress,
    )
    out = {
        "map": str(args.map),
        "algo": args.algo,
        "sessions": args.sessions,
        "episodes": args.episodes,
        "accel_episode": args.accel_episode if args.algo in ("haql", "hasarsa") else None,
        "seed": args.seed,
        "params": params.to_dict(),
        "mean_steps": [float(x) for x in res.mean_steps],
        "std_steps": [float(x) for x in res.std_steps],
        "env_steps": res.env_steps,
        "seconds": round(res.seconds, 6),
        "truncated_episodes": res.truncated_episodes,
        "shortest_path_mean": world.mean_shortest_path(),
    }
    if args.json:
        print(json.dumps(out))
    else:
        ms = res.mean_steps
        print(
            f"{args.algo} on {world!r}: {args.sessions} sessions x {args.episodes} episodes, "
            f"{res.env_steps} env steps in {res.seconds:.2f} s"
        )
        for e in sorted({0, 1, 8, 9, 10, 19, 49, 99, args.episodes - 1}):
            if 0 <= e < args.episodes:
                print(f"  episode {e + 1:6d}: {ms[e]:12.1f} +- {res.std_steps[e]:10.1f} steps")
        print(f"  shortest path (mean over starts): {world.mean_shortest_path():.2f}")
    if res.truncated_episodes:
        print(
            f"{PROG}: warning: {res.truncated_episodes} episode(s) truncated at --max-steps {args.max_steps}",
            file=sys.stderr,
        )
    return 0


def cmd_bench(args) -> int:
    """``haql-grid bench``."""
    from .bench import run_benchmark

    world = load_world(args.map if args.map else packaged_map("room55.txt"), args.map_kind, force=args.force)
    res = run_benchmark(world, seconds=args.seconds, seed=args.seed)
    res["map"] = str(args.map if args.map else "room55.txt (packaged)")
    if args.json:
        print(json.dumps(res))
    else:
        for k in ("q", "haql", "sarsa", "hasarsa", "python_reference_q"):
            if k in res:
                r = res[k]
                print(
                    f"{k:20s} {r['steps_per_second'] / 1e6:8.2f} M env-steps/s wall, "
                    f"{r['steps_per_cpu_second'] / 1e6:8.2f} M per CPU-s"
                    f"  ({r['env_steps']} steps in {r['seconds']:.2f} s)"
                )
    return 0


def cmd_fig61(args) -> int:
    """``haql-grid fig61``."""
    from .fig61 import run_fig61

    world = load_world(args.map if args.map else packaged_map("room25.txt"), args.map_kind, force=args.force)
    summary = run_fig61(
        world,
        Path(args.out),
        structure_episodes=args.structure_episodes,
        seed=args.seed,
        panels=args.panels,
    )
    print(
        json.dumps(
            {
                k: summary[k]
                for k in (
                    "policy_iteration",
                    "structure",
                    "backprop_1goal",
                    "backprop_4goals",
                    "heuristic_vs_optimal",
                )
            }
        )
    )
    print(f"figures and fig61.json written to {args.out}", file=sys.stderr)
    return 0


@cli_main(PROG)
def main(argv=None) -> int:
    """Entry point of ``haql-grid``; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MapWarning)
        try:
            t0 = time.perf_counter()
            code = args.func(args)
        except (MapError, UserError) as exc:
            _flush(caught)
            print(f"{PROG}: error: {exc}", file=sys.stderr)
            return 2
        except ValueError as exc:  # parameter validation (LearnerParams and friends)
            _flush(caught)
            print(f"{PROG}: error: {exc}", file=sys.stderr)
            return 2
        except BrokenPipeError:  # e.g. `haql-grid learn ... | head`: the reader went away; no traceback
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())  # so the flush at interpreter exit does not fail again
            return 1
        except KeyboardInterrupt:
            print(
                f"{PROG}: interrupted after {time.perf_counter() - t0:.1f} s",
                file=sys.stderr,
            )
            return 130
        _flush(caught)
    return int(code or 0)


def _flush(caught):
    for w in caught:
        if issubclass(w.category, MapWarning):
            print(f"{PROG}: warning: {w.message}", file=sys.stderr)
        else:
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)


if __name__ == "__main__":
    sys.exit(main())
