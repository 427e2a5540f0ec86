"""Cockpit latency: a websocket client on loopback drives the real viser cockpit.

Prints one JSON object: `latency_ms_p50`, `latency_ms_p95` from a move command sent to both
updated camera images received, and `steps_per_s` sustained over the run, for one client
driving back to back (the next move as soon as both images are in); `runs`: the same figures
for one client and, with `--clients N`, N clients driving their own tabs at once (each operator
their own simulator), back to back and then at a person's pace (`--pace`, moves a second per
client, each still waiting for both images). Each client is a process of its own, as a browser
tab is, so that none shares the cockpit's GIL; each run also prints the CPU a move costs the
cockpit's process and the clients (`cpu_ms_per_move`): N clients back to back on C cores take
at least N x that / C a round, whatever the scheduling. At a pace, each client's
presses come at random (exponential gaps of mean 1 / pace, seeded per client), as independent
operators' do: clients pressing in lockstep would measure four presses landing together every
time, which operators at separate stations do not do. With `--held` (the default), one
client and N then drive back to back with their scene's shirt lifted and held, the cloth
moving (a sleeping simulator, SimConfig.sleep, rests it otherwise): each tab pinches it where
the scripted operator would, through the gizmo and Space, and the bench fails unless each lift
is over 50% after the pinch and after the last timed move.
The clients speak viser's own wire format (msgpack up, zstd-compressed msgpack windows down)
like a browser. Fails if a run without the shirt held reaches p95 100 ms (issue 14's figure,
for one client and for four, set for moves in free space; the held runs are reported).
Usage: python bench/teleop.py [--steps N] [--clients N] [--pace HZ] [--no-held]
"""

from __future__ import annotations

import argparse
import json
import re
import socket
import subprocess
import sys
import tempfile
import time
from contextlib import ExitStack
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
from vbt_core.protocols.scripted import HOVER, ScriptedOperator
from vbt_core.sim import ShirtGraspEnv, SimConfig

P95_LIMIT_MS = 100  # issue 14: command to both new images, one client or four
HELD_SEED = 1000  # the scenes of the runs that hold the shirt (chosen once, before any run)
HELD_STEPS = 40  # moves per client with the shirt held: the pinch takes ~30 of the episode's 100
LIFT_SHOWN = re.compile(r"lift (\d+)%")
TAG = "bench-teleop: "  # marks the lines an operator's process prints for `measure`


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
        self.owners: dict[str, str] = {}  # scene node name -> the scope the browser echoes back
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
            if "name" in message and "owner" in message:
                self.owners[message["name"]] = message["owner"]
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


def settle(client: ViserClient, quiet: float = 0.5) -> float | None:
    """Read until the cockpit has sent nothing for `quiet` seconds; the last lift shown (0..1)."""
    lift = None
    while True:
        try:
            messages = client.receive(quiet)
        except TimeoutError:
            return lift
        for message in messages:
            found = LIFT_SHOWN.search(str((message.get("updates") or {}).get("_markdown", "")))
            lift = int(found.group(1)) / 100 if found else lift


def logged_in(port: int, token: str, seed: int | None = None) -> tuple[ViserClient, set[str], tuple[str, str]]:
    """A client logged in and recording (in scene `seed`, else a random one): (client, image
    uuids, (move up, move down) commands)."""
    client = ViserClient(port)
    client.set_value("Token", token)
    client.set_value("Log in", True)
    images = {client.wait_for_label("wrist camera"), client.wait_for_label("overhead camera")}
    moves = client.wait_for_label("Move up"), client.wait_for_label("Move down")
    if seed is not None:
        client.set_value("Seed", seed)
        client.set_value("New scene", True)
        settle(client)
    client.set_value("Start", True)
    time.sleep(2.0)
    settle(client)  # drain what login and start sent
    return client, images, moves


def drag_target(client: ViserClient, position) -> float | None:
    """Drag the 3D view's target gizmo to `position` and let go, as a mouse does; returns the
    lift shown once the arm's walk there is over."""
    gizmo = {"name": "/target", "owner": client.owners.get("/target", "")}
    client.send({"type": "TransformControlsDragStartMessage", **gizmo})
    client.send({"type": "TransformControlsUpdateMessage", **gizmo, "wxyz": (1.0, 0.0, 0.0, 0.0),
                 "position": tuple(float(x) for x in position)})
    client.send({"type": "TransformControlsDragEndMessage", **gizmo})
    return settle(client)


def hold_the_shirt(client: ViserClient, seed: int) -> None:
    """Pinch scene `seed`'s shirt where the scripted operator would and lift it 20 cm, with the
    cockpit's own controls (the gizmo, then Space): the cloth hangs from the gripper, awake."""
    env = ShirtGraspEnv(SimConfig(image_height=16, image_width=16))
    env.reset(seed=seed)
    point = np.r_[ScriptedOperator(seed).aim(env, on_shirt=True)[:2], 0.0]
    env.close()
    drag_target(client, point + [0, 0, HOVER])
    drag_target(client, point)
    client.trigger(client.wait_for_label("Toggle gripper"))
    settle(client)
    lift = drag_target(client, point + [0, 0, 0.2])
    assert lift is not None and lift > 0.5, f"scene {seed}: the shirt was not lifted (lift {lift})"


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


def read_tagged(stream, tag: str) -> str:
    """The rest of the next line of `stream` that starts with `tag` (a library may print lines
    of its own); EOFError if the stream ends first (the process at the other end failed)."""
    for line in stream:
        if line.startswith(tag):
            return line[len(tag):].strip()
    raise EOFError(f"no {tag!r} line")


def operator(port: int, token: str, index: int, steps: int, pace: float, held: bool) -> None:
    """One operator's browser tab, in a process of its own as a browser's is (run by `measure`):
    log in (and lift the shirt), say it is ready, drive on "go", print the result, and on "end"
    (every tab done driving) check the held shirt and close."""
    client, images, moves = logged_in(port, token, HELD_SEED + index if held else None)
    if held:
        hold_the_shirt(client, HELD_SEED + index)
    print(f"{TAG}ready", flush=True)
    read_tagged(sys.stdin, "go")
    cpu, started = time.process_time(), time.monotonic()
    latencies = drive(client, images, moves, steps, pace, seed=index)
    finished, cpu = time.monotonic(), time.process_time() - cpu
    print(TAG + json.dumps({"latencies": latencies, "started": started, "finished": finished, "cpu_s": cpu}), flush=True)
    read_tagged(sys.stdin, "end")
    if held:  # still held after the timed moves (one more to see the lift): they moved the cloth
        client.trigger(moves[1])
        lift = settle(client)
        if lift is None or lift <= 0.5:
            raise SystemExit(f"a held shirt fell while driving (lift {lift})")
    client.ws.close()


def measure(port: int, tokens: list[str], steps: int, pace: float = 0.0, held: bool = False) -> dict:
    """`len(tokens)` operators, each on a tab of their own in a process of their own (a browser
    shares neither the cockpit's interpreter nor its GIL), driving at once once all are ready;
    `held`: each first lifts its scene's shirt (scenes HELD_SEED, HELD_SEED + 1, ...) and moves
    it. The cockpit's CPU a move is this process's (the cockpit's threads) from "go" until every
    tab has reported."""
    with ExitStack() as stack:
        children = [stack.enter_context(subprocess.Popen(
            [sys.executable, __file__, "--operator", str(port), token, str(i), str(steps), str(pace), str(int(held))],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)) for i, token in enumerate(tokens)]

        def tell(word: str) -> None:
            for child in children:
                child.stdin.write(word + "\n")
                child.stdin.flush()

        try:
            for child in children:
                read_tagged(child.stdout, f"{TAG}ready")
            cockpit_cpu = time.process_time()
            tell("go")
            results = [json.loads(read_tagged(child.stdout, TAG)) for child in children]
            cockpit_cpu = time.process_time() - cockpit_cpu
            tell("end")
            failed = any(child.wait(timeout=120) for child in children)
        except (EOFError, BrokenPipeError):
            failed = True
        finally:
            for child in children:  # none left waiting for a word that will not come
                if child.poll() is None:
                    child.kill()
        if failed:
            raise SystemExit(f"an operator's tab failed (exit codes {[c.wait() for c in children]}; its error is above)")
    ms = 1000 * np.asarray([x for r in results for x in r["latencies"]])
    assert len(ms) == steps * len(tokens), "every client got both images of every step"
    elapsed = max(r["finished"] for r in results) - min(r["started"] for r in results)
    return {"clients": len(tokens), "pace_hz": pace or None, "shirt_held": held, "steps": steps,
            "latency_ms_p50": round(float(np.percentile(ms, 50)), 1),
            "latency_ms_p95": round(float(np.percentile(ms, 95)), 1),
            "steps_per_s_total": round(len(ms) / elapsed, 2),
            "cpu_ms_per_move": {"cockpit": round(1000 * cockpit_cpu / len(ms), 1),
                                "clients": round(1000 * sum(r["cpu_s"] for r in results) / len(ms), 1)}}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=60, help="moves per client")
    parser.add_argument("--clients", type=int, default=1, help="clients driving at once (the one-client "
                                                                "figure is measured first, in the same run)")
    parser.add_argument("--pace", type=float, default=4.0, help="moves a second per client in the paced runs "
                                                                "(0: none)")
    parser.add_argument("--held", action=argparse.BooleanOptionalAction, default=True,
                        help="also drive back to back with each tab's shirt lifted and held (the cloth awake)")
    parser.add_argument("--operator", nargs=6, help=argparse.SUPPRESS)  # one tab's process (measure)
    args = parser.parse_args()
    if args.operator:
        port, token, index, steps, pace, held = args.operator
        operator(int(port), token, int(index), int(steps), float(pace), bool(int(held)))
        return
    root = Path(tempfile.mkdtemp(prefix="vbt-bench-teleop-"))
    sessions = open_store(f"sqlite:///{root / 'vbt.db'}")
    with sessions.begin() as session:
        tokens = [add_user(session, f"bench-operator-{i}", "operator") for i in range(max(1, args.clients))]
    port = free_port()
    cockpit = CockpitServer("127.0.0.1", port, *cockpit_callbacks(sessions, root))
    counts = sorted({1, max(1, args.clients)})
    plan = [(n, 0.0, False) for n in counts] + [(n, args.pace, False) for n in counts if args.pace]
    plan += [(n, 0.0, True) for n in counts] if args.held else []
    runs = []
    try:
        for clients, pace, held in plan:
            runs.append(measure(port, tokens[:clients], HELD_STEPS if held else args.steps, pace, held))
            time.sleep(1.0)  # the tabs close
    finally:
        cockpit.stop()
    print(json.dumps({**{k: v for k, v in runs[0].items() if k not in ("clients", "shirt_held")},
                      "steps_per_s": runs[0]["steps_per_s_total"], "steps": args.steps, "cameras": 2, "image": [96, 96],
                      "runs": runs}))
    slow = [r for r in runs if not r["shirt_held"] and r["latency_ms_p95"] >= P95_LIMIT_MS]
    assert not slow, f"p95 at or over {P95_LIMIT_MS} ms: {slow}"


if __name__ == "__main__":
    main()
