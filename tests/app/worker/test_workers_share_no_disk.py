"""Machines that share no disk: the API and two workers, each on its own empty VBT_DATA_DIR,
meet through the suite's PostgreSQL (its SQLite file where it has none) and a real
S3-compatible server. A `train` worker (the GPU box) trains; its folder is then deleted; an
`evaluate` worker (a CPU box) plays the checkpoint's rollouts and the API serves its Q and V,
both from the bucket. A worker killed mid-upload registers nothing; a train job killed on one
box resumes on another."""

from __future__ import annotations

import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.parse
from pathlib import Path

import numpy as np
import obstore
from sqlalchemy import func, select

from app.artifacts import ArtifactStore
from app.db.jobs import create_job
from app.db.loading import load_transitions
from app.db.migrate import open_store
from app.db.models import Checkpoint, Episode, EvaluationEpisode, Job
from app.services.jobs import train_params as job_params
from tests.app.worker.seed import seed_store, train_params
from tests.conftest import new_database, on_shared_store, server_env, start_server
from vbt_core.learn import load_model
from vbt_core.learn.analysis import batch_values

pytestmark = on_shared_store


def worker_once(data_dir: Path, database_url: str, *args: str) -> str:
    """`vbt worker --once` on its own data folder and the shared database."""
    data_dir.mkdir(parents=True)
    done = subprocess.run([sys.executable, "-m", "app.cli", "worker", "--once", *args], cwd=data_dir,
                          env=server_env(data_dir, database_url), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout + done.stderr


def test_train_on_one_box_evaluate_on_another_and_serve_values_from_a_third(tmp_path, s3_env):
    for folder in ("shell", "api"):
        (tmp_path / folder).mkdir()
    seed_store(tmp_path / "shell" / "vbt-data")  # episodes and dataset "d", from the shell
    database_url = new_database(tmp_path / "shell" / "vbt-data")
    api = start_server(tmp_path / "api", "--no-worker", database_url=database_url)
    try:
        researcher = api.add_user("rita", "researcher")
        status, job = api.request("POST", "/api/jobs", researcher, train_params(30))
        assert status == 201, job
        gpu_box = tmp_path / "gpu-box" / "vbt-data"
        worker_once(gpu_box, database_url, "--kinds", "train")
        trained = api.request("GET", f"/api/jobs/{job['id']}", researcher)[1]
        assert trained["status"] == "done", trained["error"]
        with open_store(database_url)() as session:
            checkpoint = session.get(Checkpoint, trained["checkpoint_id"])
            key, step = checkpoint.artifact, checkpoint.step
        bucket = ArtifactStore(s3_env["VBT_ARTIFACTS_URL"], tmp_path / "reader-cache", s3_env["VBT_ARTIFACTS_ENDPOINT"])
        assert key and bucket.exists(key), "the checkpoint is in the bucket"
        shutil.rmtree(gpu_box)  # nothing after this can read the trainer's folder

        status, evaluation = api.request("POST", "/api/jobs", researcher, {
            "kind": "evaluate", "checkpoint_ids": [checkpoint.id], "episodes": 2})
        assert status == 201, evaluation
        cpu_box = tmp_path / "cpu-box" / "vbt-data"
        worker_once(cpu_box, database_url, "--kinds", "evaluate")
        status, results = api.request("GET", f"/api/evaluations/{evaluation['id']}", researcher)
        assert status == 200 and results["status"] == "done" and results["results"][0]["episodes"] == 2
        with open_store(database_url)() as session:
            played = session.scalars(select(EvaluationEpisode.episode_id).where(
                EvaluationEpisode.job_id == evaluation["id"])).all()
            assert len(played) == 2
            episode_id = session.scalars(select(Episode.id).where(Episode.protocol == "vbt").order_by(Episode.id)).first()
            data = load_transitions(session, [episode_id], {episode_id: bool(session.get(Episode, episode_id).success)})
        assert (cpu_box / "cache" / "checkpoints" / Path(key).stem).is_dir(), "the CPU box fetched it into its cache"

        status, values = api.request("GET", f"/api/checkpoints/{checkpoint.id}/values?episode={episode_id}", researcher)
        assert status == 200, values
        assert (api.data_dir / "cache" / "checkpoints" / Path(key).stem).is_dir(), "so did the API"
        expected = batch_values(load_model(bucket.checkpoint_dir(key), step), data.episode(episode_id))
        np.testing.assert_allclose(values["q"], expected[0], rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(values["v"], expected[1], rtol=1e-5, atol=1e-5)
    finally:
        api.stop()


class StallingProxy:
    """A TCP proxy in front of the S3 server that passes everything through until the first
    PUT of a checkpoint, of which it passes the headers and half of the body it has, then holds
    the rest: an upload in flight for as long as the test likes."""

    def __init__(self, upstream: str):
        self.upstream = urllib.parse.urlsplit(upstream)
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.endpoint = f"http://127.0.0.1:{self.listener.getsockname()[1]}"
        self.stalled = threading.Event()
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self) -> None:
        while True:
            client, _ = self.listener.accept()
            server = socket.create_connection((self.upstream.hostname, self.upstream.port))
            threading.Thread(target=self._pipe, args=(client, server, True), daemon=True).start()
            threading.Thread(target=self._pipe, args=(server, client, False), daemon=True).start()

    def _pipe(self, source: socket.socket, dest: socket.socket, requests: bool) -> None:
        try:
            while data := source.recv(1 << 16):
                put = re.search(rb"PUT [^ ]*/checkpoints/[^ ]* HTTP/1.1\r\n.*?\r\n\r\n", data, re.S) if requests else None
                if put and not self.stalled.is_set():
                    dest.sendall(data[:put.end() + (len(data) - put.end()) // 2])
                    self.stalled.set()
                    while source.recv(1 << 16):  # held: read and dropped until the uploader dies
                        pass
                    break
                dest.sendall(data)
        except OSError:
            pass
        finally:
            source.close()
            dest.close()


WORKER = ["-m", "app.cli", "worker", "--heartbeat", "0.3", "--timeout", "2"]


def queued_train_job(tmp_path: Path, steps: int):
    """(sessions, database URL, job id): a store seeded from the shell and a train job queued on
    it; the boxes' folders `one` and `two` made, empty."""
    for folder in ("shell", "one", "two"):
        (tmp_path / folder).mkdir()
    seed_store(tmp_path / "shell" / "vbt-data")
    database_url = new_database(tmp_path / "shell" / "vbt-data")
    sessions = open_store(database_url)
    with sessions.begin() as session:
        values = {k: v for k, v in train_params(steps).items() if k != "kind"}
        return sessions, database_url, create_job(session, "train", job_params(session, values)).id


def retried_on_box_two(tmp_path: Path, database_url: str, sessions, job_id: int) -> Job:
    """`vbt worker --once` on the second box's empty folder; the job it finished, at its second attempt."""
    retried = subprocess.run([sys.executable, *WORKER, "--once"], cwd=tmp_path / "two", capture_output=True, text=True,
                             env=server_env(tmp_path / "two" / "vbt-data", database_url), timeout=300)
    assert retried.returncode == 0, retried.stderr[-3000:]
    with sessions() as session:
        done = session.get(Job, job_id)
        assert (done.status, done.attempt) == ("done", 2), done.error
        session.expunge(done)
    return done


def checkpoint_keys(bucket: ArtifactStore) -> list[str]:
    return [meta["path"] for chunk in obstore.list(bucket.store, "checkpoints/") for meta in chunk]


def test_a_worker_killed_mid_upload_registers_nothing_and_its_job_is_retried(tmp_path, s3_env):
    sessions, database_url, job_id = queued_train_job(tmp_path, 20)
    proxy = StallingProxy(s3_env["VBT_ARTIFACTS_ENDPOINT"])
    first = subprocess.Popen([sys.executable, *WORKER], cwd=tmp_path / "one", stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL, env={**server_env(tmp_path / "one" / "vbt-data", database_url),
                                                             "VBT_ARTIFACTS_ENDPOINT": proxy.endpoint})
    try:
        assert proxy.stalled.wait(timeout=240), "the worker never uploaded its checkpoint"
    finally:
        first.send_signal(signal.SIGKILL)
        first.wait()
    bucket = ArtifactStore(s3_env["VBT_ARTIFACTS_URL"], tmp_path / "reader-cache", s3_env["VBT_ARTIFACTS_ENDPOINT"])
    with sessions() as session:
        assert session.scalar(select(func.count()).select_from(Checkpoint)) == 0, "nothing registered"
        assert session.get(Job, job_id).status == "running"
    assert checkpoint_keys(bucket) == [], "no half-written object"

    done = retried_on_box_two(tmp_path, database_url, sessions, job_id)
    with sessions() as session:
        checkpoint = session.get(Checkpoint, done.checkpoint_id)
        assert checkpoint_keys(bucket) == [checkpoint.artifact]
    assert load_model(bucket.checkpoint_dir(checkpoint.artifact), checkpoint.step).step == 20
    sessions.kw["bind"].dispose()


def test_a_train_job_killed_on_one_box_resumes_on_another_from_the_bucket(tmp_path, s3_env):
    sessions, database_url, job_id = queued_train_job(tmp_path, 400)  # a checkpoint every 40 steps
    first = subprocess.Popen([sys.executable, *WORKER], cwd=tmp_path / "one", stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL, env=server_env(tmp_path / "one" / "vbt-data", database_url))
    try:
        deadline = time.monotonic() + 240
        while True:
            with sessions() as session:
                metrics = session.get(Job, job_id).metrics or []
            if metrics and metrics[-1]["step"] >= 100:
                break
            assert time.monotonic() < deadline and first.poll() is None, "the first worker never got to step 100"
            time.sleep(0.1)
    finally:
        first.send_signal(signal.SIGKILL)
        first.wait()
    killed_at = metrics[-1]["step"]
    shutil.rmtree(tmp_path / "one")  # the first box is gone, its disk with it

    done = retried_on_box_two(tmp_path, database_url, sessions, job_id)
    resumed = [m["step"] for m in done.metrics if m["attempt"] == 2]
    assert 40 < resumed[0] <= killed_at + 8, "from the newest checkpoint in the bucket, not from step 0"
    bucket = ArtifactStore(s3_env["VBT_ARTIFACTS_URL"], tmp_path / "reader-cache", s3_env["VBT_ARTIFACTS_ENDPOINT"])
    kept = [m["path"] for chunk in obstore.list(bucket.store, "runs/") for m in chunk]
    assert len(kept) == 1 and kept[0].endswith("/360.tar"), "the run's newest intermediate checkpoint only"
    sessions.kw["bind"].dispose()
