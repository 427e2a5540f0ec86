"""Export speed and the server's memory while it streams exports: prints one JSON object.

A dataset of real 96x96 simulator frames (bench/store.py records them: frames and physics
states from the sim, replayed into the store) is loaded for training (load_dataset, both
splits) and exported with the service (LeRobot with PNG images, robomimic, and LeRobot with
video). Each is timed in a process of its own, started for it, as `vbt train` loads a dataset
and `vbt export` writes one: *_steps_per_s is the best of three rounds, loading and exporting
in turn (the video export once), timing the work alone, not the start-up. Each process starts
COLD_PAUSE_S after the one before it, so that it gets memory the machine has taken back, as
a training or export run started by hand does. (Timed one after another in one process,
loading ran 1,491-2,276 steps/s after an export and 3,106-5,086 after another load. In fresh
processes started back to back, a load right after a load took 3.96-4.11 s, one started
3-10 s later 5.3-6.7 s: this VM is slow to touch memory it has not touched lately, and a new
process reuses what the one before freed. Either way what ran before it, not loading itself,
set the figure.) Then a real `vbt serve` writes and streams the LeRobot and robomimic exports
to a client reading in 64 KB pieces, while the server's resident memory is sampled every
20 ms: server_rss_growth_mb is the largest rise over its resident memory before the first
request. Fails unless the LeRobot and robomimic exports are at least as fast as loading, and
the growth stays under 200 MB.

    vbt bench export [--steps 10000]
"""

from __future__ import annotations

import argparse
import json
import os
import runpy
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

from app.db.datasets import create_dataset
from app.db.loading import load_dataset
from app.db.migrate import open_store
from app.services.export import ExportRequest, plan_export, write_export
from vbt_core.sim import SimConfig

STORE_BENCH = runpy.run_path(str(Path(__file__).with_name("store.py")))
EPISODE_STEPS = STORE_BENCH["EPISODE_STEPS"]
RSS_LIMIT_MB = 200
ROUNDS = 3  # load and export alternate this often and the best of each counts: this machine is shared
COLD_PAUSE_S = 5.0  # between timed processes (the docstring says why)
EXPORTS = {"lerobot": ExportRequest("bench", "lerobot"), "robomimic": ExportRequest("bench", "robomimic"),
           "lerobot_video": ExportRequest("bench", "lerobot", video=True)}


def make_store(data_dir: Path, total: int) -> None:
    config = SimConfig()
    observations, states, _ = STORE_BENCH["simulate"](config, seeds=3, steps=30)
    sessions = open_store(f"sqlite:///{data_dir / 'vbt.db'}")
    STORE_BENCH["record"](sessions, config, observations, states, total)
    with sessions.begin() as session:
        create_dataset(session, "bench", {STORE_BENCH["PROTOCOL"]: 1.0}, total, holdout=0.1)
    sessions.kw["bind"].dispose()


def timed_alone(data_dir: Path, what: str) -> float:
    """Seconds `what` (load, or an EXPORTS name) takes in a new process of its own."""
    time.sleep(COLD_PAUSE_S)
    out = subprocess.run([sys.executable, __file__, "--time", what, "--data-dir", str(data_dir)],
                         check=True, capture_output=True, text=True).stdout
    return json.loads(out.splitlines()[-1])["seconds"]


def time_here(data_dir: Path, what: str) -> float:
    sessions = open_store(f"sqlite:///{data_dir / 'vbt.db'}")
    out = data_dir.parent / "out" / what
    start = time.perf_counter()
    if what == "load":
        load_both_splits(sessions)
    else:
        write_export(sessions, EXPORTS[what], out)
    return time.perf_counter() - start


def load_both_splits(sessions) -> int:
    with sessions() as session:
        return sum(len(load_dataset(session, "bench", split=split)) for split in ("train", "heldout"))


def dataset_steps(data_dir: Path) -> int:
    """The steps of the dataset's both splits, from the store's rows (loading them here would
    leave memory for the next process to reuse: the docstring says why that matters)."""
    sessions = open_store(f"sqlite:///{data_dir / 'vbt.db'}")
    with sessions() as session:
        steps = plan_export(session, EXPORTS["robomimic"]).steps
    sessions.kw["bind"].dispose()
    return steps


def rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith("VmRSS:")) / 1024


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def serve(root: Path) -> tuple[subprocess.Popen, str]:
    api_port, cockpit_port = free_port(), free_port()
    env = {**os.environ, "VBT_DATA_DIR": str(root / "vbt-data"),
           "VBT_DATABASE_URL": f"sqlite:///{root / 'vbt-data' / 'vbt.db'}"}
    process = subprocess.Popen([sys.executable, "-m", "app.cli", "serve", "--no-worker", "--api-port", str(api_port),
                                "--cockpit-port", str(cockpit_port)], cwd=root, env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    api = f"http://127.0.0.1:{api_port}"
    for _ in range(600):
        try:
            urllib.request.urlopen(api + "/api/health", timeout=2)
            return process, api
        except OSError:
            time.sleep(0.2)
    process.kill()
    raise RuntimeError("vbt serve did not come up")


def stream_through_server(root: Path) -> dict:
    process, api = serve(root)
    token = (root / "vbt-data" / "admin-token").read_text().strip()
    peak, done = [0.0], threading.Event()

    def sample() -> None:
        while not done.is_set():
            peak[0] = max(peak[0], rss_mb(process.pid))
            time.sleep(0.02)

    def get(path: str) -> int:
        request = urllib.request.Request(api + path, headers={"Authorization": f"Bearer {token}"})
        size = 0
        with urllib.request.urlopen(request, timeout=1800) as response:
            while piece := response.read(1 << 16):
                size += len(piece)
        return size

    try:
        get("/api/datasets")
        baseline = rss_mb(process.pid)
        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()
        sizes, seconds = {}, {}
        for fmt in ("lerobot", "robomimic"):
            start = time.perf_counter()
            sizes[fmt] = get(f"/api/datasets/bench/export?format={fmt}")
            seconds[fmt] = time.perf_counter() - start
        done.set()
        sampler.join()
    finally:
        process.terminate()
        process.wait(timeout=60)
    return {"server_rss_before_mb": round(baseline, 1), "server_rss_peak_mb": round(peak[0], 1),
            "server_rss_growth_mb": round(peak[0] - baseline, 1),
            "streamed_mb": {fmt: round(size / 2**20, 1) for fmt, size in sizes.items()},
            "write_and_stream_s": {fmt: round(s, 2) for fmt, s in seconds.items()}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10_000, help="steps in the dataset")
    parser.add_argument("--time", choices=["load", *EXPORTS], help=argparse.SUPPRESS)  # one timing, in this process
    parser.add_argument("--data-dir", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.time:
        print(json.dumps({"seconds": time_here(args.data_dir, args.time)}))
        return
    total = max(EPISODE_STEPS, args.steps // EPISODE_STEPS * EPISODE_STEPS)
    root = Path(tempfile.mkdtemp(prefix="vbt-bench-export-"))
    data_dir = root / "vbt-data"
    try:
        make_store(data_dir, total)
        loaded = dataset_steps(data_dir)
        load_s, export_s, sizes = [], {name: [] for name in EXPORTS}, {}
        for round_ in range(ROUNDS):
            load_s.append(timed_alone(data_dir, "load"))
            for name, request in EXPORTS.items():
                if request.video and round_:
                    continue  # not compared with loading: once is enough
                export_s[name].append(timed_alone(data_dir, name))
                out = root / "out" / name
                sizes[name] = sum(p.stat().st_size for p in out.rglob("*")) if out.is_dir() else out.stat().st_size
            shutil.rmtree(root / "out")
        server = stream_through_server(root)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    result = {
        "steps": loaded, "frame_size": [96, 96], "rounds": ROUNDS, "each_in_a_new_process": True,
        "load_for_training_steps_per_s": round(loaded / min(load_s), 1),
        **{f"export_{name}_steps_per_s": round(total / min(s), 1) for name, s in export_s.items()},
        "export_mb": {name: round(size / 2**20, 1) for name, size in sizes.items()},
        **server,
    }
    print(json.dumps(result))
    for name in ("lerobot", "robomimic"):
        assert result[f"export_{name}_steps_per_s"] >= result["load_for_training_steps_per_s"], \
            f"{name} export is slower than loading for training"
    assert result["server_rss_growth_mb"] < RSS_LIMIT_MB, f"the server grew by {result['server_rss_growth_mb']} MB"


if __name__ == "__main__":
    main()
