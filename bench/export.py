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
set the figure.) The robomimic export is also written into the artifact store, timed the same
way: a folder store on disk and a bucket on an S3-compatible server on loopback (moto's,
started here), store_*_steps_per_s, writing and uploading. Then a real `vbt serve` on that
bucket, with its worker, exports LeRobot and robomimic as jobs and streams each file from the
bucket by its link to a client reading in 64 KB pieces, while the API's resident memory is
sampled every 20 ms: server_rss_growth_mb is the largest rise over its resident memory before
the first request. Fails unless the LeRobot and robomimic exports are at least as fast as
loading, the bucket's within 2x of the folder's, and the growth stays under 200 MB.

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
import urllib.error
import urllib.request
from pathlib import Path

from app.artifacts import ArtifactStore
from app.db.datasets import create_dataset
from app.db.loading import load_dataset
from app.db.migrate import open_store
from app.services.export import ExportRequest, export_to_store, plan_export, write_export
from vbt_core.sim import SimConfig

STORE_BENCH = runpy.run_path(str(Path(__file__).with_name("store.py")))
EPISODE_STEPS = STORE_BENCH["EPISODE_STEPS"]
RSS_LIMIT_MB = 200
ROUNDS = 3  # load and export alternate this often and the best of each counts: this machine is shared
COLD_PAUSE_S = 5.0  # between timed processes (the docstring says why)
EXPORTS = {"lerobot": ExportRequest("bench", "lerobot"), "robomimic": ExportRequest("bench", "robomimic"),
           "lerobot_video": ExportRequest("bench", "lerobot", video=True)}
STORES = ("store_disk", "store_s3")  # the robomimic export into a folder store, and into the bucket
S3_ENV = {"AWS_ACCESS_KEY_ID": "bench", "AWS_SECRET_ACCESS_KEY": "bench", "AWS_REGION": "us-east-1"}
BUCKET = "vbt-bench"


def make_store(data_dir: Path, total: int) -> None:
    config = SimConfig()
    observations, states, _ = STORE_BENCH["simulate"](config, seeds=3, steps=30)
    sessions = open_store(f"sqlite:///{data_dir / 'vbt.db'}")
    STORE_BENCH["record"](sessions, config, observations, states, total)
    with sessions.begin() as session:
        create_dataset(session, "bench", {STORE_BENCH["PROTOCOL"]: 1.0}, total, holdout=0.1)
    sessions.kw["bind"].dispose()


def timed_alone(data_dir: Path, what: str, endpoint: str) -> float:
    """Seconds `what` (load, an EXPORTS name or a STORES one) takes in a new process of its own."""
    time.sleep(COLD_PAUSE_S)
    out = subprocess.run([sys.executable, __file__, "--time", what, "--data-dir", str(data_dir), "--endpoint", endpoint],
                         check=True, capture_output=True, text=True, env={**os.environ, **S3_ENV}).stdout
    return json.loads(out.splitlines()[-1])["seconds"]


def time_here(data_dir: Path, what: str, endpoint: str) -> float:
    sessions = open_store(f"sqlite:///{data_dir / 'vbt.db'}")
    out = data_dir.parent / "out" / what
    store = None
    if what in STORES:  # a new object each time (the folder, or a prefix of the bucket)
        url = str(out) if what == "store_disk" else f"s3://{BUCKET}/{time.time_ns()}"
        store = ArtifactStore(url, data_dir.parent / "cache", endpoint)
    start = time.perf_counter()
    if what == "load":
        load_both_splits(sessions)
    elif store is not None:
        export_to_store(sessions, EXPORTS["robomimic"], store)
    else:
        write_export(sessions, EXPORTS[what], out)
    return time.perf_counter() - start


def start_s3(root: Path) -> tuple[subprocess.Popen, str]:
    """moto's S3 server on loopback (a dev dependency, as for the tests), with the bucket made."""
    import boto3

    port = free_port()
    process = subprocess.Popen([str(Path(sys.executable).with_name("moto_server")), "-H", "127.0.0.1", "-p", str(port)],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    endpoint = f"http://127.0.0.1:{port}"
    for _ in range(300):
        try:
            urllib.request.urlopen(endpoint, timeout=1)
            break
        except urllib.error.HTTPError:
            break
        except OSError:
            time.sleep(0.1)
    boto3.client("s3", endpoint_url=endpoint, region_name="us-east-1", aws_access_key_id="bench",
                 aws_secret_access_key="bench").create_bucket(Bucket=BUCKET)
    return process, endpoint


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


def serve(root: Path, endpoint: str) -> tuple[subprocess.Popen, str]:
    api_port, cockpit_port = free_port(), free_port()
    env = {**os.environ, **S3_ENV, "VBT_DATA_DIR": str(root / "vbt-data"),
           "VBT_DATABASE_URL": f"sqlite:///{root / 'vbt-data' / 'vbt.db'}",
           "VBT_ARTIFACTS_URL": f"s3://{BUCKET}/served", "VBT_ARTIFACTS_ENDPOINT": endpoint}
    process = subprocess.Popen([sys.executable, "-m", "app.cli", "serve", "--api-port", str(api_port),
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


def stream_through_server(root: Path, endpoint: str) -> dict:
    process, api = serve(root, endpoint)
    token = (root / "vbt-data" / "admin-token").read_text().strip()
    peak, done = [0.0], threading.Event()

    def sample() -> None:
        while not done.is_set():
            peak[0] = max(peak[0], rss_mb(process.pid))
            time.sleep(0.02)

    def call(path: str, body: dict | None = None) -> dict:
        request = urllib.request.Request(api + path, data=None if body is None else json.dumps(body).encode(),
                                         headers={"Authorization": f"Bearer {token}", "Content-Type": "application/json"})
        with urllib.request.urlopen(request, timeout=60) as response:
            return json.loads(response.read())

    def stream(link: str) -> int:  # as a browser follows the link: no token
        size = 0
        with urllib.request.urlopen(api + link, timeout=1800) as response:
            while piece := response.read(1 << 16):
                size += len(piece)
        return size

    try:
        call("/api/datasets")
        baseline = rss_mb(process.pid)
        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()
        sizes, seconds = {}, {}
        for fmt in ("lerobot", "robomimic"):
            start = time.perf_counter()
            job = call("/api/datasets/bench/exports", {"format": fmt})
            while job["status"] in ("queued", "running"):
                time.sleep(0.5)
                job = call(f"/api/datasets/bench/exports/{job['id']}")
            assert job["status"] == "done", job
            written = time.perf_counter()
            sizes[fmt] = stream(job["download"])
            assert sizes[fmt] == job["bytes"], f"{fmt}: streamed {sizes[fmt]} of {job['bytes']} bytes"
            seconds[fmt] = {"job": round(written - start, 2), "stream": round(time.perf_counter() - written, 2)}
        done.set()
        sampler.join()
    finally:
        process.terminate()
        process.wait(timeout=60)
    return {"server_rss_before_mb": round(baseline, 1), "server_rss_peak_mb": round(peak[0], 1),
            "server_rss_growth_mb": round(peak[0] - baseline, 1),
            "streamed_mb": {fmt: round(size / 2**20, 1) for fmt, size in sizes.items()},
            "served_from": "s3 bucket (moto on loopback)", "job_and_stream_s": seconds}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10_000, help="steps in the dataset")
    parser.add_argument("--time", choices=["load", *EXPORTS, *STORES], help=argparse.SUPPRESS)  # one timing, here
    parser.add_argument("--data-dir", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--endpoint", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.time:
        print(json.dumps({"seconds": time_here(args.data_dir, args.time, args.endpoint)}))
        return
    total = max(EPISODE_STEPS, args.steps // EPISODE_STEPS * EPISODE_STEPS)
    root = Path(tempfile.mkdtemp(prefix="vbt-bench-export-"))
    data_dir = root / "vbt-data"
    s3, endpoint = start_s3(root)
    try:
        make_store(data_dir, total)
        loaded = dataset_steps(data_dir)
        load_s, export_s, sizes = [], {name: [] for name in (*EXPORTS, *STORES)}, {}
        for round_ in range(ROUNDS):
            load_s.append(timed_alone(data_dir, "load", endpoint))
            for name in (*EXPORTS, *STORES):
                if name in EXPORTS and EXPORTS[name].video and round_:
                    continue  # not compared with loading: once is enough
                export_s[name].append(timed_alone(data_dir, name, endpoint))
                out = root / "out" / name
                if name in EXPORTS:
                    sizes[name] = sum(p.stat().st_size for p in out.rglob("*")) if out.is_dir() else out.stat().st_size
            shutil.rmtree(root / "out")
        server = stream_through_server(root, endpoint)
    finally:
        s3.terminate()
        s3.wait(timeout=30)
        shutil.rmtree(root, ignore_errors=True)
    result = {
        "steps": loaded, "frame_size": [96, 96], "rounds": ROUNDS, "each_in_a_new_process": True,
        "load_for_training_steps_per_s": round(loaded / min(load_s), 1),
        **{f"export_{name}_steps_per_s": round(total / min(s), 1) for name, s in export_s.items() if name in EXPORTS},
        **{f"{name}_robomimic_steps_per_s": round(total / min(s), 1) for name, s in export_s.items() if name in STORES},
        "export_mb": {name: round(size / 2**20, 1) for name, size in sizes.items()},
        **server,
    }
    print(json.dumps(result))
    for name in ("lerobot", "robomimic"):
        assert result[f"export_{name}_steps_per_s"] >= result["load_for_training_steps_per_s"], \
            f"{name} export is slower than loading for training"
    assert result["store_s3_robomimic_steps_per_s"] >= 0.5 * result["store_disk_robomimic_steps_per_s"], \
        "writing into the bucket is over 2x slower than into a folder"
    assert result["server_rss_growth_mb"] < RSS_LIMIT_MB, f"the server grew by {result['server_rss_growth_mb']} MB"


if __name__ == "__main__":
    main()
