"""Thin MCAP reading layer: a ROS 2 bag of a robot run -> :class:`~haql_learner.core.metrics.RunData`.

Decodes with ``mcap`` + ``mcap_ros2.decoder`` from the schemas stored in the bag (no ROS installation needed).
Messages used (by schema name, whatever the topic):

* ``haql_msgs/msg/EpisodeSummary`` -> episode rows;
* ``haql_msgs/msg/LearningStep`` -> episode lengths when a summary is missing, and the paths (estimate and
  ground truth) of the episodes in ``path_episodes`` (Fig 24);
* ``haql_msgs/msg/Heuristic`` -> direction / iteration / sketch (Figs 21-22), attributed to the HAQL
  session whose steps precede it;
* ``nav_msgs/msg/OccupancyGrid`` on a topic ending in ``visits`` -> visit map (Fig 21, scaled 0-100).

Any decoding failure (truncated file, not an MCAP, unknown encoding) is a ``ValueError`` with one line.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .metrics import RunData, episode_lengths_from_steps

__all__ = ["iter_messages", "load_bag"]

_STEP = "haql_msgs/msg/LearningStep"
_SUMMARY = "haql_msgs/msg/EpisodeSummary"
_HEURISTIC = "haql_msgs/msg/Heuristic"
_GRID = "nav_msgs/msg/OccupancyGrid"


def iter_messages(path: Path, topics: list[str] | None = None):
    """Decoded ``(schema, channel, message, ros_msg)`` of a bag, with the one-line ``ValueError`` of the module.

    ``topics=None``: the topics :func:`load_bag` reads (by schema, from the summary; particle clouds are most
    of a bag's bytes), every topic when the bag has no summary.
    """
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    summary = None
    try:
        with open(path, "rb") as f:
            head = f.read(8)
        if head[:5] != b"\x89MCAP":
            raise ValueError(f"{path}: not an MCAP file (bad magic)")
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary() if topics is None else None
            if summary is not None:
                wanted = {_STEP, _SUMMARY, _HEURISTIC, _GRID}
                topics = [
                    c.topic
                    for c in summary.channels.values()
                    if c.schema_id in summary.schemas and summary.schemas[c.schema_id].name in wanted
                ]
            yield from reader.iter_decoded_messages(topics=topics)
    except ValueError as exc:
        if str(exc).startswith(str(path)):
            raise
        raise ValueError(f"{path}: unreadable MCAP bag ({type(exc).__name__}: {exc})") from None
    except OSError as exc:
        raise ValueError(f"{path}: cannot read ({exc.strerror or exc})") from None
    except Exception as exc:  # noqa: BLE001 - mcap raises many types for truncated/corrupt files
        msg = str(exc).splitlines()[0][:160] if str(exc) else ""
        if summary is not None:  # a complete file (summary read) whose messages do not decode
            raise ValueError(
                f"{path}: complete MCAP file, but its messages do not decode with the schemas it names "
                f"({type(exc).__name__}: {msg}); a foreign bag or another version of haql_msgs?"
            ) from None
        raise ValueError(
            f"{path}: truncated or corrupt MCAP bag ({type(exc).__name__}: {msg}); a recording cut "
            f"off by a crash is rebuilt by: haql-bag-recover {path}"
        ) from None


def load_bag(path: Path, path_episodes=(5,)) -> RunData:
    """Read a robot-run bag.

    Args:
        path: the ``.mcap`` file.
        path_episodes: episodes (1-based) whose paths are kept.

    Raises:
        ValueError: unreadable bag, or no learner messages in it (a foreign bag).
    """
    path = Path(path)
    data = RunData(source=str(path))
    summaries: dict[tuple, dict] = {}
    step_keys: list[tuple] = []
    paths: dict[tuple, list] = {}
    last_haql_session = None
    visits_latest = None
    seen: set[str] = set()
    for schema, channel, _, msg in iter_messages(path):
        name = schema.name if schema is not None else ""
        if name not in seen:
            _require_fields(path, name, msg)
        seen.add(name)
        if name == _STEP:
            key = (msg.algorithm, int(msg.session), int(msg.episode))
            step_keys.append((*key, int(msg.step)))
            if msg.algorithm == "haql":
                last_haql_session = int(msg.session)
            if key[2] in path_episodes:
                e, g = msg.estimate, msg.ground_truth
                paths.setdefault(key, []).append((int(msg.step), e.x, e.y, e.theta, g.x, g.y, g.theta))
        elif name == _SUMMARY:
            key = (msg.algorithm, int(msg.session), int(msg.episode))
            summaries[key] = {
                "algorithm": msg.algorithm,
                "session": int(msg.session),
                "episode": int(msg.episode),
                "steps": int(msg.steps),
                "total_reward": float(msg.total_reward),
                "reached_goal": bool(msg.reached_goal),
                "truncated": bool(msg.truncated),
                "heuristic_active": bool(msg.heuristic_active),
                "ground_truth_in_goal": bool(msg.ground_truth_in_goal),
                "wall_seconds": float(msg.wall_seconds),
            }
            start = getattr(msg, "start_ground_truth", None)  # absent in bags of older versions
            if start is not None:
                summaries[key]["start_truth"] = (float(start.x), float(start.y), float(start.theta))
            goal = [float(v) for v in getattr(msg, "goal_region", ())]
            if len(goal) == 4 and any(goal):
                data.settings["goal"] = tuple(goal)
        elif name == _HEURISTIC:
            rows, cols = int(msg.rows), int(msg.cols)
            data.grid = (float(msg.cell_size), float(msg.origin_x), float(msg.origin_y))
            key = ("haql", last_haql_session if last_haql_session is not None else 0)
            data.heuristics[key] = (
                np.asarray(msg.direction, dtype=np.float64).reshape(rows, cols),
                np.asarray(msg.iteration, dtype=np.int64).reshape(rows, cols),
                np.asarray(
                    bytearray(msg.sketch) if isinstance(msg.sketch, (bytes, bytearray)) else msg.sketch, dtype=np.uint8
                ).reshape(rows, cols)
                > 0,
            )
            if visits_latest is not None and visits_latest.shape == (rows, cols):
                data.visits[key] = visits_latest
        elif name == _GRID and channel.topic.rstrip("/").split("/")[-1] == "map":
            info = msg.info
            occ = np.asarray(msg.data, dtype=np.int16).reshape(int(info.height), int(info.width))
            data.walls = (
                occ != 0,
                float(info.resolution),
                (float(info.origin.position.x), float(info.origin.position.y)),
            )
        elif name == _GRID and channel.topic.rstrip("/").endswith("visits"):
            info = msg.info
            visits_latest = np.asarray(msg.data, dtype=np.int64).reshape(int(info.height), int(info.width))
            data.grid = (float(info.resolution), float(info.origin.position.x), float(info.origin.position.y))
    if not summaries and not step_keys:
        raise ValueError(f"{path}: no haql_msgs/LearningStep or EpisodeSummary messages (not a robot-run bag?)")
    rows = dict(summaries)
    last_episode: dict[tuple, int] = {}
    for alg, ses, ep, _ in step_keys:
        last_episode[(alg, ses)] = max(last_episode.get((alg, ses), 0), ep)
    for r in episode_lengths_from_steps(step_keys):
        # An episode without summary counts only if a later one started (it ended; its summary was lost);
        # the last one of a session without summary was cut off by the end of the recording.
        if r["episode"] < last_episode[(r["algorithm"], r["session"])]:
            rows.setdefault((r["algorithm"], r["session"], r["episode"]), r)
    data.episodes = [rows[k] for k in sorted(rows)]
    for key, pts in paths.items():
        pts.sort()
        data.paths[key] = np.asarray([p[1:] for p in pts], dtype=np.float64)
    if visits_latest is not None and not data.visits:
        data.visits[("haql", last_haql_session or 0)] = visits_latest
    data.notes += _missing_topics(
        path, seen, last_haql_session is not None, visits_latest is not None, data.walls is not None
    )
    return data


_FIELDS = {
    _STEP: ("algorithm", "session", "episode", "step", "estimate", "ground_truth"),
    _SUMMARY: ("algorithm", "session", "episode", "steps", "reached_goal"),
    _HEURISTIC: ("rows", "cols", "direction", "iteration", "sketch"),
}


def _require_fields(path: Path, schema: str, msg) -> None:
    """A message named like ours must have our fields (a foreign bag can reuse the names)."""
    missing = [f for f in _FIELDS.get(schema, ()) if not hasattr(msg, f)]
    if missing:
        raise ValueError(
            f"{path}: {schema} messages lack {', '.join(missing)}: a foreign definition of the type "
            "(not a bag of this haql_msgs)"
        )


def _missing_topics(path: Path, seen: set, haql: bool, visits: bool, walls: bool) -> list[str]:
    """Report lines naming the topics a robot-run bag should hold but ``path`` does not."""
    missing = []
    if _SUMMARY not in seen:
        missing.append(
            "episode_summary (haql_msgs/msg/EpisodeSummary): episode rows rebuilt from learning_step; "
            "the last episode of each session is not counted"
        )
    if _STEP not in seen:
        missing.append("learning_step (haql_msgs/msg/LearningStep): no paths (Fig 24)")
    if haql and _HEURISTIC not in seen:
        missing.append("heuristic (haql_msgs/msg/Heuristic): no heuristic (Figs 21-22)")
    if haql and not visits:
        missing.append("structure/visits (nav_msgs/msg/OccupancyGrid): no visit map (Fig 21)")
    if not walls:
        missing.append("map (nav_msgs/msg/OccupancyGrid): figures without walls")
    return [f"{path}: topic missing: {m}" for m in missing]
