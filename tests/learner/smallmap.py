"""A small map_server arena for graph tests: 2.5 m x 2.5 m box (5 x 5 learner cells), goal in the upper right."""

from pathlib import Path

import numpy as np
from PIL import Image

GEOMETRY = {
    "cells_x": 5,
    "cells_y": 5,
    "cell_size": 0.5,
    "heading_sectors": 16,
    "goal_x_min": 1.5,
    "goal_x_max": 2.0,
    "goal_y_min": 1.5,
    "goal_y_max": 2.0,
}


def write_small_map(directory: Path) -> Path:
    """Write small.yaml + small.pgm (0.05 m pixels, 0.1 m outer walls); return the yaml path."""
    directory.mkdir(parents=True, exist_ok=True)
    img = np.full((50, 50), 254, dtype=np.uint8)
    img[:2, :] = img[-2:, :] = 0
    img[:, :2] = img[:, -2:] = 0
    Image.fromarray(img).save(directory / "small.pgm")
    y = directory / "small.yaml"
    y.write_text(
        "image: small.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    return y


def launch_cmd(
    map_yaml: Path, bag: Path, algorithms: str, episodes: int, cap: int, seed: int, *extra: str, sessions: int = 1
) -> list:
    """``haql-launch`` of ``sessions`` sessions per algorithm on the small map (its grid and goal), plus ``extra``
    flags; one session at a time in the root namespace (``--concurrency 1``) unless ``extra`` says otherwise."""
    import sys

    cmd = [sys.executable, "-m", "haql_learner.cli.launcher", "--algorithms", algorithms, "--sessions", str(sessions)]
    cmd += ["--concurrency", "1"]
    cmd += ["--episodes", str(episodes), "--max-steps", str(cap), "--seed", str(seed), "--map", str(map_yaml)]
    cmd += ["--bag", str(bag), "--timeout", "30", *extra]
    for k, v in GEOMETRY.items():
        cmd += ["--set", f"{k}={v}"]
    return cmd
