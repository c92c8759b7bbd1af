"""Graph actions/s with and without the scene node and the live view (Foxglove WebSocket), same seed.

    ./haql exec python scripts/bench_live.py [--repeat 2] [--episodes 3] [--max-steps 600] [--seed 0]

Runs the same ``haql-launch`` session (demo room, 10,000 particles) in three set-ups, interleaved ``--repeat``
times so a change in the machine's load hits all of them alike:

* ``bare``: ``--no-scene``, no live view (the graph with TF);
* ``scene``: the scene node (markers), the default;
* ``live``: the scene node and ``--live`` with no client connected (the live node subscribes to nothing then);
* ``live+client``: the scene node and ``--live`` with a WebSocket client subscribed to every channel (more than
  the Foxglove app with the shipped layout subscribes to), counting the messages and bytes it receives.

Rates are the bench's (``haql_learner.cli.bench.graph_rate``: first to last ``learning_step`` in the bag, start-up
excluded). Every run must take the same steps per episode.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import socket
import statistics
import struct
import sys
import tempfile
import threading
import time
from pathlib import Path


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Client(threading.Thread):
    """A Foxglove-protocol client that subscribes to every advertised channel until stopped."""

    def __init__(self, port: int):
        super().__init__(daemon=True)
        self.port, self.stop, self.messages, self.bytes = port, False, 0, 0

    def run(self) -> None:
        asyncio.run(self._main())

    async def _main(self) -> None:
        import websockets

        while not self.stop:
            try:
                ws = await websockets.connect(
                    f"ws://127.0.0.1:{self.port}",
                    subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"],
                    max_size=None,
                )
                break
            except OSError:
                await asyncio.sleep(0.2)
        else:
            return
        subscribed: set = set()
        async with ws:
            while not self.stop:
                try:
                    frame = await asyncio.wait_for(ws.recv(), timeout=0.5)
                except asyncio.TimeoutError:
                    continue
                except websockets.ConnectionClosed:
                    return
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg.get("op") == "advertise":
                        new = [
                            {"id": c["id"], "channelId": c["id"]} for c in msg["channels"] if c["id"] not in subscribed
                        ]
                        subscribed.update(c["channelId"] for c in new)
                        if new:
                            await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                elif frame and frame[0] == 1:
                    struct.unpack_from("<BIQ", frame)
                    self.messages += 1
                    self.bytes += len(frame)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=2)
    p.add_argument("--episodes", type=int, default=3)
    p.add_argument("--max-steps", type=int, default=600)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--particles", type=int, default=10000)
    a = p.parse_args()
    from haql_learner.cli.bench import graph_rate
    from haql_learner.cli.launcher import main as launch
    from haql_learner.cli.main_job import DEMO_GEOMETRY, DEMO_MAP

    base = [
        "--algorithms",
        "q",
        "--sessions",
        "1",
        "--episodes",
        str(a.episodes),
        "--max-steps",
        str(a.max_steps),
        "--seed",
        str(a.seed),
        "--particles",
        str(a.particles),
        "--map",
        str(DEMO_MAP),
        "--no-progress",
    ]
    base += [x for k, v in DEMO_GEOMETRY.items() for x in ("--set", f"{k}={v}")]
    rates: dict[str, list[float]] = {"bare": [], "scene": [], "live": [], "live+client": []}
    steps = set()
    with tempfile.TemporaryDirectory(prefix="haql_bench_live_") as tmp:
        for r in range(a.repeat):
            for name in rates:
                bag = Path(tmp) / f"{name}_{r}.mcap"
                extra, client = [], None
                if name == "bare":
                    extra = ["--no-scene"]
                if name.startswith("live"):
                    port = _free_port()
                    extra = ["--live", "--live-port", str(port)]
                if name == "live+client":
                    client = Client(port)
                    client.start()
                t = time.perf_counter()
                code = launch(base + ["--bag", str(bag), "--run-name", f"{name}_{r}"] + extra)
                if client is not None:
                    client.stop = True
                    client.join(5)
                if code != 0:
                    print(f"bench_live: error: {name} run failed (exit {code})", file=sys.stderr)
                    return 1
                g = graph_rate(bag)
                steps.add(tuple(g["steps"]))
                rates[name].append(g["actions_per_s"])
                got = f", client received {client.messages} messages ({client.bytes / 1e6:.1f} MB)" if client else ""
                print(
                    f"{name:11s} run {r}: {g['actions']} actions, {g['actions_per_s']:.0f} actions/s "
                    f"(wall {time.perf_counter() - t:.0f} s){got}",
                    flush=True,
                )
    for name, v in rates.items():
        print(f"{name:11s} median {statistics.median(v):.0f} actions/s  (runs {', '.join(f'{x:.0f}' for x in v)})")
    print(f"same steps per episode in every run: {'yes' if len(steps) == 1 else 'NO'} {sorted(steps)}")
    return 0 if len(steps) == 1 else 1


if __name__ == "__main__":
    sys.exit(main())
