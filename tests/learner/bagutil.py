"""Write small ROS 2 profile MCAP bags of learner messages for analysis tests (independent of the recorder)."""

from pathlib import Path

from mcap_ros2.writer import Writer

_SEP = "=" * 80 + "\n"
_DEPS = {
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "geometry_msgs/Pose2D": "float64 x\nfloat64 y\nfloat64 theta\n",
}
_MSG_DIR = Path(__file__).resolve().parents[2] / "src" / "haql_msgs" / "msg"


def full_text(name: str, deps=("std_msgs/Header", "builtin_interfaces/Time")) -> str:
    text = (_MSG_DIR / f"{name}.msg").read_text()
    for d in deps:
        text += "\n" + _SEP + f"MSG: {d}\n" + _DEPS[d]
    return text


def header(t_ns: int) -> dict:
    return {"stamp": {"sec": t_ns // 10**9, "nanosec": t_ns % 10**9}, "frame_id": "map"}


def write_bag(path: Path, episodes, heuristic=None, starts=None, goal=(9.25, 9.75, 9.25, 9.75)):
    """episodes: list of (algorithm, session, episode, [(est(x,y,th), truth(x,y,th)), ...], reached).

    ``starts``: {(session, episode): (x, y, theta)} true start poses (default: the first true pose).
    """
    with open(path, "wb") as f:
        w = Writer(f)
        step_schema = w.register_msgdef(
            "haql_msgs/msg/LearningStep",
            full_text("LearningStep", ("std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Pose2D")),
        )
        sum_schema = w.register_msgdef(
            "haql_msgs/msg/EpisodeSummary",
            full_text("EpisodeSummary", ("std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Pose2D")),
        )
        h_schema = w.register_msgdef("haql_msgs/msg/Heuristic", full_text("Heuristic"))
        t = 1
        for alg, ses, ep, poses, reached in episodes:
            for i, (est, tru) in enumerate(poses, 1):
                t += 10**8
                w.write_message(
                    "/learning_step",
                    step_schema,
                    {
                        "header": header(t),
                        "algorithm": alg,
                        "session": ses,
                        "episode": ep,
                        "step": i,
                        "state": 0,
                        "action": 0,
                        "next_state": 0,
                        "reward": -10.0,
                        "heuristic_active": False,
                        "heuristic_action": False,
                        "exploratory": False,
                        "bumped": False,
                        "estimate": dict(zip(["x", "y", "theta"], est)),
                        "ground_truth": dict(zip(["x", "y", "theta"], tru)),
                    },
                    log_time=t,
                    publish_time=t,
                )
            t += 10**8
            w.write_message(
                "/episode_summary",
                sum_schema,
                {
                    "header": header(t),
                    "algorithm": alg,
                    "session": ses,
                    "episode": ep,
                    "steps": len(poses),
                    "total_reward": -10.0 * len(poses),
                    "reached_goal": reached,
                    "truncated": not reached,
                    "heuristic_active": False,
                    "ground_truth_in_goal": reached,
                    "wall_seconds": 0.1,
                    "start_ground_truth": dict(zip(["x", "y", "theta"], (starts or {}).get((ses, ep), poses[0][1]))),
                    "goal_region": list(goal),
                },
                log_time=t,
                publish_time=t,
            )
            if heuristic is not None and alg == "haql" and ep == 4:
                t += 1
                w.write_message("/heuristic", h_schema, {"header": header(t), **heuristic}, log_time=t, publish_time=t)
        w.finish()


def write_string_bag(path: Path, type_name: str = "std_msgs/msg/String", topic: str = "/chatter") -> Path:
    """A valid MCAP with one message of ``type_name`` whose definition is ``string data`` (a foreign bag)."""
    with open(path, "wb") as f:
        w = Writer(f)
        sch = w.register_msgdef(type_name, "string data\n")
        w.write_message(topic, sch, {"data": "hi"}, log_time=1, publish_time=1)
        w.finish()
    return path
