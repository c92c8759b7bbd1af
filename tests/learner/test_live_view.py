"""Watching and replaying a run: TF tree, scene markers, the Foxglove live view, its bad inputs.

One short graph run on the small map (real mcl node, 2,000 particles, ``haql-launch --live`` on a free port) serves
every test of this module: while it runs a WebSocket client speaking the Foxglove WebSocket protocol subscribes and
decodes ``sonar``, ``odom`` and ``mcl_pose`` with mcap_ros2's CDR decoder (from the advertised schemas, no rclpy),
two more live nodes are started (first) with a taken port and an unknown topic (each must fail in one line
with exit code 2 while the graph keeps running); then the bag is read with mcap's reader and mcap_ros2's decoder.
"""

from __future__ import annotations

import asyncio
import functools
import json
import math
import os
import socket
import struct
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("haql_msgs")
websockets = pytest.importorskip("websockets")

from smallmap import launch_cmd, write_small_map

pytestmark = pytest.mark.timeout(240)

SEED, EPISODES, CAP, PARTICLES = 3, 4, 600, 2000
WANTED = ("/sonar", "/odom", "/mcl_pose")
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
"""What the Foxglove app offers. foxglove-sdk 0.30.3 accepts only ``foxglove.sdk.v1``: the Foxglove WebSocket
protocol (``foxglove.websocket.v1``) under its new name, the same messages (README, "Live view")."""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _decoder(channel: dict):
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    schema = Schema(
        id=1, name=channel["schemaName"], encoding=channel["schemaEncoding"], data=channel["schema"].encode()
    )
    return DecoderFactory().decoder_for(channel["encoding"], schema)


async def _client(port: int, deadline: float) -> tuple[dict, dict]:
    """Connect, collect the advertised channels, subscribe to WANTED, decode one message of each."""
    uri = f"ws://127.0.0.1:{port}"
    while True:
        try:
            ws = await websockets.connect(uri, subprotocols=SUBPROTOCOLS, max_size=None)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.2)
    channels: dict[int, dict] = {}
    subscribed: dict[int, str] = {}
    decoded: dict[str, object] = {}
    async with ws:
        assert ws.subprotocol == "foxglove.sdk.v1"
        while len(decoded) < len(WANTED):
            if time.monotonic() > deadline:
                seen = [c["topic"] for c in channels.values()]
                raise AssertionError(f"only decoded {sorted(decoded)}; channels {seen}")
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=1.0)
            except asyncio.TimeoutError:
                continue
            except websockets.ConnectionClosed:
                break  # the run ended (see live_run)
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get("op") == "advertise":
                    new = []
                    for ch in msg["channels"]:
                        channels[ch["id"]] = ch
                        if ch["topic"] in WANTED and ch["id"] not in subscribed.values():
                            sid = len(subscribed) + 1
                            subscribed[sid] = ch["id"]
                            new.append({"id": sid, "channelId": ch["id"]})
                    if new:
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                continue
            opcode, sid, log_time = struct.unpack_from("<BIQ", frame)
            assert opcode == 1  # MessageData
            ch = channels[subscribed[sid]]
            decoded.setdefault(ch["topic"], (_decoder(ch)(frame[13:]), log_time, ch))
    return {c["topic"]: c for c in channels.values()}, decoded


@pytest.fixture(scope="module")
def live_run(tmp_path_factory):
    """One short graph run with the live view; run a second time if a live consumer missed data. The live view
    and the scene node only listen (they never hold the loop back), so like any live view they see a topic from
    the moment their subscription matched its publisher: in a run of a few seconds a client can miss a topic or
    the scene its sonar cones. The bag never misses anything (tested below, without a rerun's help: the rerun
    looks only at what the live consumers saw). Two incomplete runs fail the tests."""
    for attempt in range(2):
        out = _live_run(tmp_path_factory.mktemp(f"live{attempt}"))
        got = _bag(out["bag"], ["/scene/sonar"]) if out["bag"].exists() else {"/scene/sonar": []}
        cones = any(m.markers for _, m in got["/scene/sonar"])
        if out["rc"] != 0 or (len(out.get("decoded", {})) == len(WANTED) and cones):
            break
    return out


def _live_run(tmp: Path) -> dict:
    y = write_small_map(tmp / "map")
    bag = tmp / "bags" / "run.mcap"
    port = _free_port()
    extra = ["--acceleration-episode", "3", "--particles", str(PARTICLES), "--set", "visit_threshold=1.0"]
    cmd = launch_cmd(y, bag, "haql", EPISODES, CAP, SEED, *extra, "--live", "--live-port", str(port))
    launch = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out: dict = {"bag": bag, "port": port}
    try:
        first = launch.stdout.readline()  # "haql-launch: run NAME, ROS_DOMAIN_ID=N, ..." (before any node starts)
        domain = first.split("ROS_DOMAIN_ID=")[1].split(",")[0]
        # While the graph runs, at the same time (the run is short): the client of the launcher's live view, and two
        # bad live nodes, a taken port (held here) and an unknown topic, which must each fail alone.
        env = dict(os.environ, ROS_DOMAIN_ID=domain, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        live = [sys.executable, "-m", "haql_ros.live", "--ros-args"]
        out["running_before"] = launch.poll() is None  # the bad live nodes start while the graph runs
        with socket.socket() as held, ThreadPoolExecutor(3) as pool:
            held.bind(("127.0.0.1", 0))
            held.listen()
            run = functools.partial(subprocess.run, env=env, capture_output=True, text=True, timeout=120)
            taken = pool.submit(run, live + ["-p", f"port:={held.getsockname()[1]}"])
            unknown = pool.submit(
                run, live + ["-p", "port:=0", "-p", "topics:=[/sonar,/no_such_topic]", "-p", "topic_timeout:=2.0"]
            )
            client = pool.submit(asyncio.run, _client(port, time.monotonic() + 120))
            out["channels"], out["decoded"] = client.result()
            out["taken"], out["unknown"] = taken.result(), unknown.result()
        stdout, stderr = launch.communicate(timeout=200)
    finally:
        if launch.poll() is None:
            launch.kill()
            launch.communicate()
    out["rc"], out["stdout"], out["stderr"] = launch.returncode, first + stdout, stderr
    return out


def _bag(bag: Path, topics):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = {t: [] for t in topics}
    with open(bag, "rb") as f:
        for _, channel, message, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
            topics=list(topics)
        ):
            out[channel.topic].append((message.log_time, msg))
    return out


def _ns(stamp) -> int:
    return int(stamp.sec) * 10**9 + int(stamp.nanosec)


def _yaw(q) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def _pose(t) -> tuple[float, float, float]:
    return t.transform.translation.x, t.transform.translation.y, _yaw(t.transform.rotation)


def _compose(a, b):
    c, s = math.cos(a[2]), math.sin(a[2])
    return a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2]


def test_run_finished_and_live_view_served_cdr(live_run):
    """The graph ran to the end; the client saw the channels with ros2msg schemas and decoded the raw CDR."""
    assert live_run["rc"] == 0, live_run["stdout"] + live_run["stderr"]
    ch = live_run["channels"]
    for topic, type_name in (
        ("/sonar", "haql_msgs/msg/SonarArray"),
        ("/odom", "nav_msgs/msg/Odometry"),
        ("/mcl_pose", "geometry_msgs/msg/PoseWithCovarianceStamped"),
    ):
        assert ch[topic]["encoding"] == "cdr" and ch[topic]["schemaEncoding"] == "ros2msg"
        assert ch[topic]["schemaName"] == type_name
    dec = live_run["decoded"]
    sonar, odom, pose = dec["/sonar"][0], dec["/odom"][0], dec["/mcl_pose"][0]
    assert len(sonar.ranges) == 8 and all(sonar.min_range <= r <= sonar.max_range for r in sonar.ranges)
    assert sonar.header.frame_id == "base_link" and odom.header.frame_id == "odom"
    assert odom.child_frame_id == "base_link" and pose.header.frame_id == "map"
    assert all(math.isfinite(v) for v in (odom.pose.pose.position.x, pose.pose.pose.position.y))


def test_bad_input_one_line_exit_2_graph_keeps_running(live_run):
    """A taken port and an unknown topic: one line each, exit code 2, and the run still finished cleanly."""
    for key, words in (("taken", "port"), ("unknown", "/no_such_topic")):
        r = live_run[key]
        assert r.returncode == 2, (key, r.stdout, r.stderr)
        lines = [s for s in r.stderr.splitlines() if s.strip()]
        assert len(lines) == 1 and lines[0].startswith("live: error: ") and words in lines[0], r.stderr
        assert "Traceback" not in r.stderr
    # they failed while the graph ran, and the run still ended cleanly with every episode recorded
    assert live_run["running_before"] and live_run["rc"] == 0
    episodes = _bag(live_run["bag"], ["/episode_summary"])["/episode_summary"]
    assert [m.episode for _, m in episodes] == list(range(1, EPISODES + 1))


def test_tf_tree_chains_map_odom_base_link_and_equals_the_estimate(live_run):
    """Every mcl_pose stamp has map -> odom (mcl) and odom -> base_link (simulator); composed = the estimate."""
    from haql_sim.robot import SONAR_MOUNTS

    data = _bag(live_run["bag"], ["/tf", "/tf_static", "/mcl_pose", "/ground_truth"])
    edges: dict[tuple[str, str], dict[int, tuple]] = {}
    for _, msg in data["/tf"]:
        for t in msg.transforms:
            edges.setdefault((t.header.frame_id, t.child_frame_id), {})[_ns(t.header.stamp)] = _pose(t)
    assert set(edges) == {("odom", "base_link"), ("map", "odom"), ("map", "base_link_truth")}
    poses = {_ns(m.header.stamp): m.pose.pose for _, m in data["/mcl_pose"]}
    assert len(poses) > EPISODES * 5
    # Every stamp, the first reset's included: the simulator and mcl offer their services only once the recorder
    # matched each of their topics, /tf too (haql_ros.robots.offer_when_matched; issue 15's start-up race).
    assert set(poses) == set(edges[("map", "odom")])
    assert set(poses) <= set(edges[("odom", "base_link")])
    for stamp, p in poses.items():
        if stamp not in edges[("map", "odom")] or stamp not in edges[("odom", "base_link")]:
            continue
        x, y, th = _compose(edges[("map", "odom")][stamp], edges[("odom", "base_link")][stamp])
        assert math.isclose(x, p.position.x, abs_tol=1e-9) and math.isclose(y, p.position.y, abs_tol=1e-9)
        assert abs(math.remainder(th - _yaw(p.orientation), 2 * math.pi)) < 1e-9
    truths = edges[("map", "base_link_truth")]
    assert {_ns(m.header.stamp) for _, m in data["/ground_truth"]} <= set(truths)
    for _, m in data["/ground_truth"]:
        if _ns(m.header.stamp) not in truths:
            continue
        truth = truths[_ns(m.header.stamp)]
        np.testing.assert_allclose(truth[:2], [m.pose.pose.position.x, m.pose.pose.position.y], atol=1e-12)
    static = [t for _, m in data["/tf_static"] for t in m.transforms]
    assert [(t.header.frame_id, t.child_frame_id) for t in static] == [("base_link", f"sonar_{k}") for k in range(8)]
    np.testing.assert_allclose([_pose(t) for t in static], SONAR_MOUNTS, atol=1e-6)  # float32 mounts in SonarArray


def test_heuristic_arrows_match_the_heuristic_message_cell_for_cell(live_run):
    """scene/heuristic after the heuristic: one ARROW per defined cell (id = cell), centred, along its direction."""
    data = _bag(
        live_run["bag"],
        ["/heuristic", "/scene/heuristic", "/scene/policy", "/greedy_policy", "/scene/walls", "/scene/sonar"],
    )
    assert len(data["/heuristic"]) == 1
    h = data["/heuristic"][0][1]
    d = np.asarray(h.direction, dtype=np.float64).reshape(h.rows, h.cols)
    assert np.isfinite(d).sum() > 3
    arrays = [m for _, m in data["/scene/heuristic"]]
    assert arrays
    for arr in arrays:
        arrows = {m.id: m for m in arr.markers if m.action == 0}
        assert sorted(arrows) == np.flatnonzero(np.isfinite(d.ravel())).tolist()
        for cell, m in arrows.items():
            iy, ix = divmod(cell, h.cols)
            a, b = m.points
            cx, cy = h.origin_x + (ix + 0.5) * h.cell_size, h.origin_y + (iy + 0.5) * h.cell_size
            assert math.isclose((a.x + b.x) / 2, cx, abs_tol=1e-6) and math.isclose((a.y + b.y) / 2, cy, abs_tol=1e-6)
            assert abs(math.remainder(math.atan2(b.y - a.y, b.x - a.x) - d.flat[cell], 2 * math.pi)) < 1e-9
            assert m.header.frame_id == "map" and m.type == 0  # ARROW
    # the learned policy and the rest of the scene are there too
    assert data["/greedy_policy"] and data["/scene/policy"]
    last = data["/greedy_policy"][-1][1]
    assert len(last.greedy_action) == h.rows * h.cols * last.heading_sectors
    walls = data["/scene/walls"][-1][1].markers[0]
    assert walls.type == 6 and len(walls.points) == 50 * 50 - 46 * 46  # the small map's two-pixel border
    cones = next(m for _, m in reversed(data["/scene/sonar"]) if m.markers).markers[0]  # the last drawn cones
    assert cones.header.frame_id == "base_link" and len(cones.points) == 8 * 4 * 3
