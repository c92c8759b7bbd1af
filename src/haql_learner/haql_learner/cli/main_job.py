"""``haql-main``: the README's main job -- a short full-graph run, recorded and analysed.

Launches the node graph (``haql-launch``) on haql_sim's default 10 m arena (Sec. 6.3) for one HAQL and one
Q-learning session of 6 episodes with a 3,000-step cap, records ``bags/<run>.mcap``, runs ``haql-analyze`` on
the bag, and prints where the report and figures are. With seed 0 both sessions share episodes 1-4 (3,000,
506, 1,465 and 3,000 steps: two of them capped); HAQL then takes 36 and 55 steps with the heuristic built from
them, Q-learning hits the cap twice (the in-process driver gives the same numbers: the drivers are equivalent).
``--arena demo`` runs the shipped 5 m x 5 m demo room instead (``maps/demo_room.yaml``: 10 x 10 cells, one
interior wall, a pillar; goal 4.25 <= x, y <= 4.75 m).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from haql_core.cli_errors import cli_main

__all__ = ["DEMO_GEOMETRY", "DEMO_MAP", "main"]

DEMO_MAP = Path(__file__).resolve().parents[1] / "maps" / "demo_room.yaml"
"""The shipped 5 m x 5 m demo room (map_server yaml + pgm)."""

DEMO_GEOMETRY = {
    "cells_x": 10,
    "cells_y": 10,
    "goal_x_min": 4.25,
    "goal_x_max": 4.75,
    "goal_y_min": 4.25,
    "goal_y_max": 4.75,
}
"""State grid and goal region of the demo room (0.5 m cells, 16 sectors as in the paper)."""


@cli_main("haql-main")
def main(argv=None) -> int:
    """Console entry point ``haql-main``."""
    p = argparse.ArgumentParser(prog="haql-main", description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=6, help="episodes per session (6: the heuristic acts in 5-6)")
    p.add_argument("--max-steps", type=int, default=3000, help="step cap per episode (3000)")
    p.add_argument("--particles", type=int, default=10000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--run-name", default="", help="default main_<UTC time>")
    p.add_argument("--bags", default="bags", help="bag directory")
    p.add_argument("--overwrite", action="store_true", help="replace the bag of an existing --run-name")
    p.add_argument(
        "--arena",
        choices=("paper", "demo"),
        default="paper",
        help="paper: haql_sim's default 10 m arena of Sec. 6.3 (default); demo: the 5 m demo room",
    )
    p.add_argument("--live", action="store_true", help="serve the run live to the Foxglove app (haql-launch --live)")
    p.add_argument("--live-port", type=int, default=8765, help="port of the live view (8765)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (off anyway when not on a terminal)")
    a = p.parse_args(argv)
    from .analysis import analyze_path
    from .launcher import main as launch

    name = a.run_name or time.strftime("main_%Y%m%d_%H%M%S", time.gmtime())
    bag = Path(a.bags) / f"{name}.mcap"
    if bag.exists() and not a.overwrite:
        print(
            f"haql-main: error: {bag} exists; refusing to overwrite a recording (choose another --run-name or "
            "pass --overwrite)",
            file=sys.stderr,
        )
        return 2
    # one robot at a time in the root namespace: the scene node draws it, the live view shows it as ROS users expect
    extra = ["--concurrency", "1"] + (["--overwrite"] if a.overwrite else [])
    if a.live:
        extra += ["--live", "--live-port", str(a.live_port)]
    if a.no_progress:
        extra += ["--no-progress"]
    if a.arena == "demo":
        extra += ["--map", str(DEMO_MAP)]
        for k, v in DEMO_GEOMETRY.items():
            extra += ["--set", f"{k}={v}"]
    code = launch(
        [
            "--algorithms",
            "haql,q",
            "--sessions",
            "1",
            "--episodes",
            str(a.episodes),
            "--max-steps",
            str(a.max_steps),
            "--particles",
            str(a.particles),
            "--seed",
            str(a.seed),
            "--bag",
            str(bag),
            "--run-name",
            name,
            *extra,
        ]
    )
    if code != 0:
        print(f"haql-main: the graph run failed (exit {code}); see the haql-launch message above", file=sys.stderr)
        return code
    try:
        report = analyze_path(bag, Path("results") / name)
    except ValueError as exc:
        print(f"haql-main: error: {exc}", file=sys.stderr)
        return 2
    print(f"haql-main: bag      {bag}")
    print(f"haql-main: report   {report}")
    print(
        f"haql-main: figures  {report.parent}/fig21_visits_sketch.png, fig22_heuristic.png, "
        "fig23_learning_curve.png, fig24_paths.png"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
