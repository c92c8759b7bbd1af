"""Draw what the shipped Foxglove layout shows, from a bag, with matplotlib (no Foxglove app on this machine).

    ./haql exec python scripts/render_scene.py BAG OUT.png [--algorithm haql] [--episode 5] [--at 0.5]

Left, the layout's 3D panel seen from above in the ``map`` frame: ``scene/walls``, the particle cloud, the
heuristic arrows (``scene/heuristic``), the current episode's path (``scene/path``), the goal region, the robot
outline placed by TF (``map -> odom -> base_link`` at the stamp) and the sonar cones of that stamp
(``scene/sonar``, placed by the same TF). Right, the layout's plot (steps per episode from ``episode_summary``)
and its raw messages panel (the ``learning_step`` at that moment). The moment: fraction ``--at`` of the chosen
episode's ``learning_step`` messages (default: HAQL, the first episode after acceleration).
Everything is read with mcap's reader and mcap_ros2's decoder, as a visualiser reads the bag.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np


def _ns(stamp) -> int:
    return int(stamp.sec) * 10**9 + int(stamp.nanosec)


def _yaw(q) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def _compose(a, b):
    c, s = math.cos(a[2]), math.sin(a[2])
    return a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2]


def _apply(pose, xy: np.ndarray) -> np.ndarray:
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.column_stack([pose[0] + c * xy[:, 0] - s * xy[:, 1], pose[1] + s * xy[:, 0] + c * xy[:, 1]])


def _last_before(items, t):
    best = None
    for lt, msg in items:
        if lt <= t:
            best = msg
        else:
            break
    return best


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("bag", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("--algorithm", default="haql")
    p.add_argument("--episode", type=int, default=0, help="episode to show (default: the last one of --algorithm)")
    p.add_argument("--at", type=float, default=0.6, help="fraction of the episode's steps (0..1)")
    a = p.parse_args()
    if not a.bag.is_file():
        print(f"render_scene: error: {a.bag} not found", file=sys.stderr)
        return 2
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    topics = [
        "/tf",
        "/scene/walls",
        "/scene/heuristic",
        "/scene/sonar",
        "/scene/path",
        "/scene/robot",
        "/particle_cloud",
        "/learning_step",
        "/episode_summary",
    ]
    data = {t: [] for t in topics}
    with open(a.bag, "rb") as f:
        for _, ch, m, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(topics=topics):
            data[ch.topic].append((m.log_time, msg))
    for v in data.values():
        v.sort(key=lambda item: item[0])
    steps = [(lt, s) for lt, s in data["/learning_step"] if s.algorithm == a.algorithm]
    if not steps:
        print(f"render_scene: error: no {a.algorithm} learning_step in {a.bag}", file=sys.stderr)
        return 2
    episode = a.episode or max(s.episode for _, s in steps)
    steps = [(lt, s) for lt, s in steps if s.episode == episode]
    # The moment: a scene/sonar message fired during the episode (the scene node publishes 4 times a second), so
    # every marker drawn is one a visualiser shows at that moment.
    by_stamp = {_ns(s.header.stamp): (lt, s) for lt, s in steps}
    fired = [(lt, m) for lt, m in data["/scene/sonar"] if _ns(m.markers[0].header.stamp) in by_stamp]
    if fired:
        t_log, sonar_now = fired[min(len(fired) - 1, int(a.at * len(fired)))]
        stamp = _ns(sonar_now.markers[0].header.stamp)
        step = by_stamp[stamp][1]
    else:
        t_log, step = steps[min(len(steps) - 1, int(a.at * len(steps)))]
        stamp, sonar_now = _ns(step.header.stamp), None
    tf = {}
    for _, msg in data["/tf"]:
        for tr in msg.transforms:
            tf[(tr.header.frame_id, tr.child_frame_id, _ns(tr.header.stamp))] = (
                tr.transform.translation.x,
                tr.transform.translation.y,
                _yaw(tr.transform.rotation),
            )

    fig = plt.figure(figsize=(13, 7.2))
    gs = fig.add_gridspec(2, 2, width_ratios=[1.55, 1], height_ratios=[1, 1.1])
    ax = fig.add_subplot(gs[:, 0])
    ax.set_facecolor("#f4f4f4")
    walls = _last_before(data["/scene/walls"], t_log)
    if walls is not None:
        w = walls.markers[0]
        pts = np.array([[q.x, q.y] for q in w.points])
        ax.scatter(pts[:, 0], pts[:, 1], s=4, marker="s", color="#404050", label="scene/walls")
    cloud = _last_before(data["/particle_cloud"], t_log)
    if cloud is not None:
        xy = np.array([[q.position.x, q.position.y] for q in cloud.poses])
        ax.scatter(xy[:, 0], xy[:, 1], s=1, color="#1f77b4", alpha=0.3, label=f"particle_cloud ({len(xy)})")
    heur = _last_before(data["/scene/heuristic"], t_log)
    if heur is not None:
        arrows = [m for m in heur.markers if m.action == 0]
        for m in arrows:
            p0, p1 = m.points
            ax.annotate(
                "",
                xy=(p1.x, p1.y),
                xytext=(p0.x, p0.y),
                arrowprops=dict(arrowstyle="-|>", color="#d62728", alpha=0.75, lw=1.0),
            )
        ax.plot([], [], color="#d62728", label=f"scene/heuristic ({len(arrows)} cells)")
    path = _last_before(data["/scene/path"], t_log)
    if path is not None:
        for m in path.markers:
            if m.ns == "path" and m.points:
                xy = np.array([[q.x, q.y] for q in m.points])
                ax.plot(xy[:, 0], xy[:, 1], color="#e6b800", lw=2, label="scene/path (estimates)")
            if m.ns == "goal":
                ax.add_patch(
                    plt.Rectangle(
                        (m.pose.position.x - m.scale.x / 2, m.pose.position.y - m.scale.y / 2),
                        m.scale.x,
                        m.scale.y,
                        color="#2ca02c",
                        alpha=0.35,
                        label="goal",
                    )
                )
    m2o, o2b = tf.get(("map", "odom", stamp)), tf.get(("odom", "base_link", stamp))
    truth = tf.get(("map", "base_link_truth", stamp))
    robot = _last_before(data["/scene/robot"], t_log)
    if m2o and o2b and robot is not None:
        base = _compose(m2o, o2b)
        outline = np.array([[q.x, q.y] for q in robot.markers[0].points])
        xy = _apply(base, outline)
        ax.plot(xy[:, 0], xy[:, 1], color="#ff7f0e", lw=2, label="robot (map→odom→base_link)")
        if truth:
            xt = _apply(truth, outline)
            ax.plot(xt[:, 0], xt[:, 1], color="#777777", lw=1, ls="--", label="ground truth frame")
        if sonar_now is not None:  # placed by the TF of its own stamp (= the moment's)
            tri = np.array([[q.x, q.y] for q in sonar_now.markers[0].points]).reshape(-1, 3, 2)
            polys = [_apply(base, t) for t in tri]
            ax.add_collection(PolyCollection(polys, facecolor="#1a99ff", alpha=0.3, edgecolor="none"))
            ax.plot([], [], color="#1a99ff", lw=6, alpha=0.3, label="scene/sonar (as fired)")
    ax.set_aspect("equal")
    ax.set_title(f"3D panel, frame map (top view): {a.algorithm} episode {episode}, step {step.step}")
    ax.legend(loc="upper left", fontsize=7, framealpha=0.85)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")

    ax2 = fig.add_subplot(gs[0, 1])
    for alg, colour, label in (("haql", "#d62728", "HAQL"), ("q", "#1f77b4", "Q-learning")):
        ep = [(s.episode, s.steps) for lt, s in data["/episode_summary"] if s.algorithm == alg and lt <= t_log]
        if ep:
            e, n = zip(*ep)
            ax2.plot(e, n, "o-", color=colour, label=label)
    ax2.set_title("Plot: /episode_summary.steps")
    ax2.set_xlabel("episode")
    ax2.set_ylabel("steps")
    ax2.legend(fontsize=8)
    ax3 = fig.add_subplot(gs[1, 1])
    ax3.axis("off")
    fields = [
        "algorithm",
        "session",
        "episode",
        "step",
        "state",
        "action",
        "next_state",
        "reward",
        "heuristic_active",
        "heuristic_action",
        "exploratory",
        "bumped",
    ]
    text = "\n".join(
        [f"header.stamp: {stamp / 1e9:.3f} s"]
        + [f"{k}: {getattr(step, k)}" for k in fields]
        + [
            f"estimate: x {step.estimate.x:.3f}, y {step.estimate.y:.3f}, θ {step.estimate.theta:.3f}",
            f"ground_truth: x {step.ground_truth.x:.3f}, y {step.ground_truth.y:.3f}, θ {step.ground_truth.theta:.3f}",
        ]
    )
    ax3.text(0.0, 1.0, text, va="top", family="monospace", fontsize=8)
    ax3.set_title("Raw Messages: /learning_step", loc="left")
    fig.suptitle(f"{a.bag.name}: the shipped Foxglove layout, drawn with matplotlib from the bag", fontsize=10)
    fig.tight_layout()
    a.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.out, dpi=110)
    print(f"render_scene: wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
