"""An export job's worker killed with -9 in the middle of writing leaves nothing in the store
(a half-written export sits in its own cache, under a name nothing serves); the job is
claimed again by another worker, on another data folder, which writes the whole export into
the S3 bucket. Its download, cut halfway and resumed with a Range request, is a local
`vbt export` of the same dataset file for file."""

from __future__ import annotations

import filecmp
import os
import signal
import subprocess
import sys
import time
import zipfile

import obstore

from app.artifacts import artifact_store
from tests.app.export.checks import check_lerobot
from tests.app.export.test_export_api import download
from tests.conftest import new_database, server_env, start_server

BODY = {"format": "lerobot", "video": True}


def worker(root, data_dir, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "app.cli", "worker", "--heartbeat", "0.3", "--timeout", "2", *args],
                            cwd=root, env=server_env(data_dir, new_database(root / "vbt-data")),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def test_a_killed_export_is_never_served_and_is_retried(store_root, sessions, s3_env, tmp_path):
    server = start_server(store_root, "--no-worker")
    token = server.add_user("rita", "researcher")
    try:
        status, job = server.request("POST", "/api/datasets/d/exports", token, BODY)
        assert status == 202 and job["status"] == "queued"
        first = worker(store_root, tmp_path / "box-one")
        cache = tmp_path / "box-one" / "cache" / "exports"
        deadline = time.monotonic() + 120
        while not (cache.exists() and any(".partial-" in p.name for p in cache.iterdir())):
            assert time.monotonic() < deadline and first.poll() is None, "the export never started"
            time.sleep(0.002)
        os.kill(first.pid, signal.SIGKILL)
        first.wait(timeout=30)
        assert [m for chunk in obstore.list(artifact_store().store, "exports/") for m in chunk] == [], "nothing stored"
        status, shown = server.request("GET", f"/api/datasets/d/exports/{job['id']}", token)
        assert shown["status"] == "running" and shown["download"] is None

        second = worker(store_root, tmp_path / "box-two", "--once")
        assert second.wait(timeout=300) == 0
        status, done = server.request("GET", f"/api/datasets/d/exports/{job['id']}", token)
        assert done["status"] == "done" and done["file_name"] == "d-v1-all-lerobot-video.zip", done
        half = done["bytes"] // 2
        assert download(server, done["download"], tmp_path / "d.zip", {"Range": f"bytes=0-{half - 1}"})[0] == 206
        assert download(server, done["download"], tmp_path / "d.zip", {"Range": f"bytes={half}-"}, append=True)[0] == 206
    finally:
        server.stop()
    with zipfile.ZipFile(tmp_path / "d.zip") as archive:
        archive.extractall(tmp_path / "served")
    served = tmp_path / "served" / "d-v1-all-lerobot-video"
    check_lerobot(served, sessions)
    local = subprocess.run([sys.executable, "-m", "app.cli", "export", "d", "--format", "lerobot", "--video",
                            "--out", str(tmp_path / "local")], cwd=store_root, env=server_env(store_root / "vbt-data"),
                           capture_output=True, text=True, timeout=300)
    assert local.returncode == 0, local.stderr
    _same_tree(served, tmp_path / "local")


def _same_tree(a, b) -> None:
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    _, mismatch, errors = filecmp.cmpfiles(a, b, [str(f) for f in files], shallow=False)
    assert (mismatch, errors) == ([], [])
