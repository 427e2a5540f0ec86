"""Cockpit latency: a websocket client on loopback drives the real viser cockpit.

Prints one JSON object: `latency_ms_p50`, `latency_ms_p95` from a move command sent to both
updated camera images received, and `steps_per_s` sustained over the run, for one client
driving back to back (the next move as soon as both images are in); `runs`: the same figures
for one client and, with `--clients N`, N clients driving their own tabs at once (each operator
their own simulator), back to back and then at a person's pace (`--pace`, moves a second per
client, each still waiting for both images), in the same process. At a pace, each client's
presses come at random (exponential gaps of mean 1 / pace, seeded per client), as independent
operators' do: clients pressing in lockstep would measure four presses landing together every
time, which operators at separate stations do not do. The clients speak
viser's own wire format (msgpack up, zstd-compressed msgpack windows down) like a browser.
Fails if any run's p95 reaches 100 ms (issue 14's figure, for one client and for four).
Usage: python bench/teleop.py [--steps N] [--clients N] [--pace HZ]
"""

from __future__ import annotations

import argparse
import json
import socket
import tempfile
import threading
import time
from pathlib import Path

import msgspec
import numpy as np
import viser
import zstandard
from websockets.sync.client import connect

from app.auth import add_user
from app.db.migrate import open_store
from app.server import cockpit_callbacks
from app.teleop.cockpit import CockpitServer

P95_LIMIT_MS = 100  # issue 14: command to both new images, one client or four


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ViserClient:
    """Just enough of the browser's side of viser: GUI elements by label, updates, commands."""

    def __init__(self, port: int):
        self.ws = connect(f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"],
                          max_size=None, open_timeout=30)
        self.by_label: dict[str, str] = {}
        self._zstd = zstandard.ZstdDecompressor()
        # viser counts a client as connected once it reports its camera, as a browser does.
        self.send({"type": "ViewerCameraMessage", "wxyz": (1.0, 0.0, 0.0, 0.0), "position": (1.2, 0.0, 0.8),
                   "fov": 1.0, "near": 0.01, "far": 100.0, "image_height": 900, "image_width": 1400,
                   "look_at": (0.45, 0.0, 0.05), "up_direction": (0.0, 0.0, 1.0)})

    def receive(self, timeout: float) -> list[dict]:
        raw = self.ws.recv(timeout=timeout)
        size = int.from_bytes(raw[:8], "little")
        compressed = int.from_bytes(raw[8:16], "little")
        window = msgspec.msgpack.decode(self._zstd.decompress(raw[16:16 + compressed], max_output_size=size))
        for message in window["messages"]:
            label = (message.get("props") or {}).get("label")
            if label and "uuid" in message:
                self.by_label[label] = message["uuid"]
        return window["messages"]

    def wait_for_label(self, label: str, timeout: float = 60.0) -> str:
        deadline = time.monotonic() + timeout
        while label not in self.by_label:
            self.receive(max(0.01, deadline - time.monotonic()))
        return self.by_label[label]

    def send(self, message: dict) -> None:
        self.ws.send(msgspec.msgpack.encode(message))

    def set_value(self, label: str, value) -> None:
        self.send({"type": "GuiUpdateMessage", "uuid": self.wait_for_label(label), "updates": {"value": value}})

    def trigger(self, uuid: str) -> None:
        self.send({"type": "CommandTriggerMessage", "uuid": uuid})


def logged_in(port: int, token: str) -> tuple[ViserClient, set[str], tuple[str, str]]:
    """A client logged in and recording: (client, image uuids, (move up, move down) commands)."""
    client = ViserClient(port)
    client.set_value("Token", token)
    client.set_value("Log in", True)
    images = {client.wait_for_label("wrist camera"), client.wait_for_label("overhead camera")}
    moves = client.wait_for_label("Move up"), client.wait_for_label("Move down")
    client.set_value("Start", True)
    time.sleep(2.0)
    while True:  # drain what login and start sent
        try:
            client.receive(0.5)
        except TimeoutError:
            break
    return client, images, moves


def drive(client: ViserClient, images: set[str], moves: tuple[str, str], steps: int, pace: float,
          seed: int) -> list[float]:
    """Seconds from each move command to both of its camera images; with `pace`, `pace` moves a
    second on average at random times (else the next as soon as both images are in)."""
    latencies, rng, due = [], np.random.default_rng(seed), time.perf_counter()
    for i in range(steps):
        if pace:
            due += rng.exponential(1.0 / pace)
            time.sleep(max(0.0, due - time.perf_counter()))
        sent = time.perf_counter()
        client.trigger(moves[i % 2])
        pending = set(images)
        while pending:
            for message in client.receive(30.0):
                if message.get("type") == "GuiUpdateMessage" and "_data" in message.get("updates", {}):
                    pending.discard(message["uuid"])
        latencies.append(time.perf_counter() - sent)
    return latencies


def measure(port: int, tokens: list[str], steps: int, pace: float = 0.0) -> dict:
    """`len(tokens)` operators, each on a tab of their own, driving at once."""
    clients = [logged_in(port, token) for token in tokens]
    results: list[list[float]] = [[] for _ in clients]

    def run(i: int) -> None:
        results[i] = drive(*clients[i], steps, pace, seed=i)

    threads = [threading.Thread(target=run, args=(i,)) for i in range(len(clients))]
    started = time.perf_counter()
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    elapsed = time.perf_counter() - started
    for client, _, _ in clients:
        client.ws.close()
    ms = 1000 * np.asarray([x for r in results for x in r])
    assert len(ms) == steps * len(tokens), "every client got both images of every step"
    return {"clients": len(tokens), "pace_hz": pace or None, "latency_ms_p50": round(float(np.percentile(ms, 50)), 1),
            "latency_ms_p95": round(float(np.percentile(ms, 95)), 1),
            "steps_per_s_total": round(len(ms) / elapsed, 2)}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=60, help="moves per client")
    parser.add_argument("--clients", type=int, default=1, help="clients driving at once (the one-client "
                                                                "figure is measured first, in the same run)")
    parser.add_argument("--pace", type=float, default=4.0, help="moves a second per client in the paced runs "
                                                                "(0: none)")
    args = parser.parse_args()
    root = Path(tempfile.mkdtemp(prefix="vbt-bench-teleop-"))
    sessions = open_store(f"sqlite:///{root / 'vbt.db'}")
    with sessions.begin() as session:
        tokens = [add_user(session, f"bench-operator-{i}", "operator") for i in range(max(1, args.clients))]
    port = free_port()
    cockpit = CockpitServer("127.0.0.1", port, *cockpit_callbacks(sessions, root))
    counts = sorted({1, max(1, args.clients)})
    plan = [(n, 0.0) for n in counts] + [(n, args.pace) for n in counts if args.pace]
    runs = []
    try:
        for clients, pace in plan:
            runs.append(measure(port, tokens[:clients], args.steps, pace))
            time.sleep(1.0)  # the tabs close
    finally:
        cockpit.stop()
    print(json.dumps({**{k: v for k, v in runs[0].items() if k != "clients"},
                      "steps_per_s": runs[0]["steps_per_s_total"], "steps": args.steps, "cameras": 2, "image": [96, 96],
                      "runs": runs}))
    slow = [r for r in runs if r["latency_ms_p95"] >= P95_LIMIT_MS]
    assert not slow, f"p95 at or over {P95_LIMIT_MS} ms: {slow}"


if __name__ == "__main__":
    main()
