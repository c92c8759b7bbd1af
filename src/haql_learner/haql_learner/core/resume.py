"""Resume of ``haql-robot reproduce``: which stored sessions count as done, and what happens to broken ones.

A session counts as done only if both its files load completely (the JSON parses, every NPZ array
decompresses) and they match the run's settings (algorithm, session, seed, environment, particles, learner
parameters, number of episodes). A broken or mismatching session is named on stderr, its files are moved to
``sessions/corrupt/`` (never deleted) and the session runs again, so the results equal an uninterrupted run.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np

from .results import session_path

__all__ = ["check_session", "quarantine", "session_done"]


def check_session(root: Path, algorithm: str, session: int, expected: dict) -> str:
    """'' if the session's files load and match ``expected`` (seed, env, particles, sim, learner), else why."""
    js = session_path(root, algorithm, session)
    npz = js.with_suffix(".npz")
    reading = js
    try:
        doc = json.loads(js.read_text())
        meta = doc["meta"]
        if doc["algorithm"] != algorithm or int(doc["session"]) != session:
            return f"holds {doc['algorithm']} session {doc['session']}"
        for key in ("seed", "env", "particles", "sim"):
            if key in expected and meta.get(key) != expected[key]:
                return f"made with {key} {meta.get(key)!r}, not {expected[key]!r}"
        stored = meta.get("learner", {})
        diff = sorted(k for k in stored if k in expected["learner"] and stored[k] != expected["learner"][k])
        if diff:
            return f"made with other learner parameters ({', '.join(diff)})"
        if len(doc["episodes"]) != int(expected["learner"]["episodes"]):
            return f"holds {len(doc['episodes'])} of {expected['learner']['episodes']} episodes"
        if not npz.is_file():
            return f"{npz.name} is missing"
        reading = npz
        with np.load(npz, allow_pickle=False) as z:
            for name in z.files:
                z[name]  # decompress everything: a truncated file fails here
    except Exception as exc:  # noqa: BLE001 - JSONDecodeError, BadZipFile, EOFError, KeyError, zlib.error, ...
        text = " ".join(str(exc).split())[:120]
        return f"{reading.name} is unreadable ({type(exc).__name__}{': ' + text if text else ''})"
    return ""


def quarantine(root: Path, algorithm: str, session: int) -> Path:
    """Move the session's files to ``sessions/corrupt/`` (numbered if taken); return that directory."""
    js = session_path(root, algorithm, session)
    dest = js.parent / "corrupt"
    dest.mkdir(exist_ok=True)
    for f in (js, js.with_suffix(".npz")):
        if f.exists():
            target, n = dest / f.name, 1
            while target.exists():
                target, n = dest / f"{f.stem}.{n}{f.suffix}", n + 1
            os.replace(f, target)
    return dest


def session_done(root: Path, algorithm: str, session: int, expected: dict) -> bool:
    """True if the session is stored intact; a broken one is named, moved aside and reported as not done."""
    js = session_path(root, algorithm, session)
    if not js.exists():
        return False  # never finished (an NPZ without its JSON is rewritten by the rerun)
    why = check_session(root, algorithm, session, expected)
    if not why:
        return True
    dest = quarantine(root, algorithm, session)
    print(f"haql-robot: warning: {js}: {why}; moved to {dest}/, running the session again", file=sys.stderr, flush=True)
    return False
