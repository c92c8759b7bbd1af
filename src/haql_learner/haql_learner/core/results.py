"""Result files of robot runs: one JSON + one NPZ per session, read back into :class:`~.metrics.RunData`.

Layout of a results directory (STYLE.md, convention 9)::

    <dir>/config.json                   arguments, seed, git commit, package versions
    <dir>/sessions/<alg>_<k>.json       per-episode records of session k (tidy rows) + session config
    <dir>/sessions/<alg>_<k>.npz        visits, heuristic (direction, iteration, sketch), recorded paths
    <dir>/episodes.csv                  all per-episode rows (written by the analysis)

A session's files are written atomically once the session is complete, so an interrupted batch resumes
by skipping the sessions whose JSON exists.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from .metrics import RunData
from .session import SessionResult

__all__ = ["load_results", "session_path", "write_session"]


def session_path(root: Path, algorithm: str, session: int) -> Path:
    """JSON path of one session's results (the NPZ sits next to it)."""
    return Path(root) / "sessions" / f"{algorithm}_{session:03d}.json"


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    tmp.write_bytes(data)
    tmp.replace(path)


def write_session(root: Path, algorithm: str, session: int, result: SessionResult, meta: dict) -> Path:
    """Write one finished session; the JSON is written last and marks the session complete."""
    js = session_path(root, algorithm, session)
    js.parent.mkdir(parents=True, exist_ok=True)
    arrays = {"visits": result.visits}
    if result.heuristic is not None:
        arrays["heuristic_direction"] = result.heuristic.direction
        arrays["heuristic_iteration"] = result.heuristic.iteration
        arrays["heuristic_sketch"] = result.heuristic.sketch
    for ep, p in result.paths.items():
        arrays[f"path_{ep}"] = p
    npz = js.with_suffix(".npz")
    tmp = npz.with_name(npz.name + f".tmp{os.getpid()}.npz")
    np.savez_compressed(tmp, **arrays)
    tmp.replace(npz)
    doc = {
        "algorithm": algorithm,
        "session": session,
        "meta": meta,
        "episodes": [dict(e.__dict__) for e in result.episodes],
    }
    _atomic_write_bytes(js, json.dumps(doc, indent=1).encode())
    return js


def _arena_walls(root: Path):
    """Walls of the arena the run used (config.json: env and map), or None."""
    try:
        cfg = json.loads((root / "config.json").read_text())
    except (OSError, ValueError):
        return None
    if cfg.get("env") not in ("sim", "sim-truth", "ideal-arena"):
        return None
    try:
        from haql_core.occupancy_map import load_map

        if cfg.get("map"):
            m = load_map(cfg["map"])
        else:
            from haql_sim.arena import load_default_map

            m = load_default_map()
        return m.occupied, float(m.resolution), tuple(m.origin)
    except Exception:  # noqa: BLE001 - the figures are drawn without walls then
        return None


def _settings(root: Path) -> dict:
    """What the optimum needs from config.json: map, translation_stop, epsilon (absent = defaults)."""
    try:
        cfg = json.loads((root / "config.json").read_text())
    except (OSError, ValueError):
        return {}
    out = {"map": cfg.get("map", "") or "", "env": cfg.get("env", "sim")}
    if "translation_stop" in cfg.get("sim", {}):
        out["translation_stop"] = cfg["sim"]["translation_stop"]
    elif "sim" not in cfg:
        out["translation_stop"] = "contact"  # results of versions before the setting stopped at contact
    if "epsilon" in cfg.get("learner", {}):
        out["epsilon"] = cfg["learner"]["epsilon"]
    return out


def load_results(root: Path) -> RunData:
    """Read every complete session under ``root/sessions``.

    Raises:
        ValueError: no session files, or a malformed file (the message names it).
    """
    root = Path(root)
    files = sorted((root / "sessions").glob("*.json"))
    if not files:
        raise ValueError(f"{root}: no session results (expected {root}/sessions/<alg>_<k>.json)")
    data = RunData(source=str(root))
    data.walls = _arena_walls(root)
    data.settings = _settings(root)
    for js in files:
        try:
            doc = json.loads(js.read_text())
            alg, k = doc["algorithm"], int(doc["session"])
            data.episodes.extend(doc["episodes"])
            npz = js.with_suffix(".npz")
            if npz.exists():
                with np.load(npz, allow_pickle=False) as z:
                    data.visits[(alg, k)] = z["visits"]
                    if "heuristic_direction" in z:
                        data.heuristics[(alg, k)] = (
                            z["heuristic_direction"],
                            z["heuristic_iteration"],
                            z["heuristic_sketch"],
                        )
                    for name in z.files:
                        if name.startswith("path_"):
                            data.paths[(alg, k, int(name[5:]))] = z[name]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"{js}: malformed session result ({exc})") from None
    return data
