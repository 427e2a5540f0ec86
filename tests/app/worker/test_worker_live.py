"""The worker for real: `vbt serve --no-worker` on a seeded SQLite store, `vbt worker`
subprocesses (one killed with SIGKILL mid-training), and the REST API over what they made."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from sqlalchemy import select

from app.db.loading import load_transitions
from app.db.migrate import open_store
from app.db.models import Checkpoint, Dataset, DatasetEpisode, Episode, EvaluationEpisode, LabelRequest
from tests.app.worker.seed import seed_store, train_params, vbt
from tests.conftest import TEST_STORE, server_env, start_server
from vbt_core.learn import load_model
from vbt_core.learn.analysis import KEY_KINDS, batch_values

# What a labeler's queue may say, and nothing else (as tests/app/labels/test_labels_api.py).
NEXT_KEYS, ITEM_KEYS, TALLY_KEYS = {"item", "remaining", "tally"}, {"key", "final", "recent"}, \
    {"votes", "success", "failure"}


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("worker")
    seed_store(root / "vbt-data")
    live = start_server(root, "--no-worker")
    live.researcher = live.add_user("rita", "researcher")
    yield live
    live.stop()


def start_worker(server, *args: str) -> subprocess.Popen:
    log = server.data_dir.parent / f"worker-{time.monotonic_ns()}.log"
    worker = subprocess.Popen([sys.executable, "-m", "app.cli", "worker", "--heartbeat", "0.3", "--timeout", "2",
                               *args], cwd=server.data_dir.parent, env=server_env(server), stdout=log.open("w"),
                              stderr=subprocess.STDOUT)
    worker.log = log
    return worker


def wait_job(server, job_id: int, until, timeout: float = 150) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        status, job = server.request("GET", f"/api/jobs/{job_id}", server.researcher)
        assert status == 200, job
        if until(job):
            return job
        time.sleep(0.1)
    raise AssertionError(f"job {job_id} never got there: {job}")


def post_job(server, body: dict) -> dict:
    status, job = server.request("POST", "/api/jobs", server.researcher, body)
    assert status == 201, job
    return job


def test_bad_jobs_are_refused_naming_the_field(server):
    status, body = server.request("POST", "/api/jobs", server.researcher, {**train_params(5), "dataset": "nope"})
    assert status == 404 and "nope" in body["detail"], "what a job names must be stored"
    status, body = server.request("POST", "/api/jobs", server.researcher, {**train_params(5), "algo": "ppo"})
    assert status == 422
    status, body = server.request("POST", "/api/jobs", server.researcher, {**train_params(5), "encoders": "many"})
    assert status == 422 and "encoders" in body["detail"]
    operator = server.add_user("olga", "operator")
    assert server.request("POST", "/api/jobs", operator, train_params(5))[0] == 403


def test_worker_killed_mid_training_resumes_from_its_checkpoint(server):
    job = post_job(server, train_params(400))
    assert job["status"] == "queued" and job["progress"] == 0 and job["checkpoint_id"] is None
    assert (job["params"]["dataset"], job["params"]["version"]) == ("d", 1)  # the version resolved
    config = job["params"]["config"]  # the whole TrainConfig, intervals scaled to the steps
    assert {"algo": "iql", "steps": 400, "log_every": 8, "checkpoint_every": 40}.items() <= config.items()
    first = start_worker(server)
    running = wait_job(server, job["id"], lambda j: j["metrics"] and j["metrics"][-1]["step"] >= 100)
    first.send_signal(signal.SIGKILL)
    first.wait()
    killed_at = running["metrics"][-1]["step"]
    second = start_worker(server, "--once")
    done = wait_job(server, job["id"], lambda j: j["status"] in ("done", "failed"))
    second.wait(timeout=60)
    assert done["status"] == "done", done["error"]
    assert done["attempt"] == 2 and done["progress"] == 1 and done["checkpoint_id"] is not None
    steps = [m["step"] for m in done["metrics"]]
    assert steps == sorted(set(steps)) and steps[-1] == 400
    resumed = [m["step"] for m in done["metrics"] if m["attempt"] == 2]
    assert 40 < resumed[0] <= killed_at + 8  # from the last checkpoint (every 40 steps), not from zero
    status, checkpoints = server.request("GET", "/api/checkpoints", server.researcher)
    assert status == 200
    assert {"id": done["checkpoint_id"], "dataset": "d", "algo": "iql", "step": 400}.items() <= checkpoints[0].items()


def test_cancel_stops_a_running_job(server):
    """The worker stops training at once: with --once it exits (the queue is empty) long before
    its 100,000 steps, saying it lost the job."""
    job = post_job(server, {**train_params(100_000), "seed": 5})
    worker = start_worker(server, "--once")
    try:
        wait_job(server, job["id"], lambda j: j["progress"] > 0)
        status, cancelled = server.request("POST", f"/api/jobs/{job['id']}/cancel", server.researcher)
        assert status == 200 and cancelled["status"] == "cancelled"
        assert worker.wait(timeout=30) == 0, "the worker kept training a cancelled job"
        assert f"job {job['id']} lost" in worker.log.read_text()
        after = server.request("GET", f"/api/jobs/{job['id']}", server.researcher)[1]
        assert after["status"] == "cancelled" and after["progress"] < 0.01
        listed = server.request("GET", "/api/jobs", server.researcher)[1]
        assert [j["status"] for j in listed if j["id"] == job["id"]] == ["cancelled"]
    finally:
        if worker.poll() is None:
            worker.kill()
            worker.wait()


def model_values(server, checkpoint: dict, episode_id: int):
    """Q and V of the checkpoint's model, loaded here, over the stored episode."""
    with open_store(server.database_url)() as session:
        row = session.get(Checkpoint, checkpoint["id"])
        data = load_transitions(session, [episode_id], {episode_id: bool(session.get(Episode, episode_id).success)})
        return batch_values(load_model(row.path, row.step), data.episode(episode_id))


def test_values_one_per_step_with_key_events(server):
    """The values served are the model's, and the key-step means are the means, over the held-out
    vbt episodes holding all three key events, at each one's first event of each kind."""
    checkpoint = server.request("GET", "/api/checkpoints", server.researcher)[1][0]
    heldout = server.request("GET", "/api/research/datasets/d/episodes?split=heldout", server.researcher)[1]
    assert heldout
    served, first = {}, {}  # per held-out episode its values; per key-step episode its first step of each kind
    for episode in heldout:
        status, values = server.request("GET", f"/api/checkpoints/{checkpoint['id']}/values?episode={episode['id']}",
                                        server.researcher)
        assert status == 200, values
        stored = server.request("GET", f"/api/episodes/{episode['id']}", server.researcher)[1]
        assert len(values["q"]) == len(values["v"]) == values["num_steps"] == stored["num_steps"]
        assert values["key_events"] == stored["key_events"]
        q, v = model_values(server, checkpoint, episode["id"])
        np.testing.assert_allclose(values["q"], q, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(values["v"], v, rtol=1e-5, atol=1e-6)
        served[episode["id"]] = values
        steps = {}
        for event in sorted(values["key_events"], key=lambda e: e["step"]):
            steps.setdefault(event["kind"], event["step"])
        if episode["protocol"] == "vbt" and set(KEY_KINDS) <= set(steps):
            first[episode["id"]] = steps
    assert first, "the scripted VBT episodes hold all three key events"
    status, summary = server.request("GET", f"/api/checkpoints/{checkpoint['id']}/key-steps", server.researcher)
    assert status == 200 and summary["episode_ids"] == sorted(first) and summary["episodes"] == len(first)
    for kind, at in summary["key_steps"].items():
        for head in ("q", "v"):
            found = [served[i][head][min(first[i][kind], served[i]["num_steps"] - 1)] for i in first]
            assert at[head]["n"] == len(first) and at[head]["mean"] == pytest.approx(np.mean(found), rel=1e-5)
    status, compared = server.request("GET", f"/api/checkpoints/key-steps?checkpoint={checkpoint['id']}"
                                      f"&checkpoint={checkpoint['id']}&dataset=d&version=1", server.researcher)
    assert status == 200 and compared == [summary, summary]
    with open_store(server.database_url).begin() as session:  # held out: what the checkpoint trained on
        trained = session.scalars(select(DatasetEpisode.episode_id).join(Dataset).where(
            Dataset.name == "d", DatasetEpisode.split == "train")).all()
        session.add(Dataset(name="d-train", version=1, label_source="simulator", spec={},
                            members=[DatasetEpisode(episode_id=i, split="heldout") for i in trained]))
    status, refused = server.request("GET", f"/api/checkpoints/key-steps?checkpoint={checkpoint['id']}&dataset=d-train",
                                     server.researcher)
    assert status == 409 and f"checkpoint {checkpoint['id']} was trained on" in refused["detail"]
    status, hist = server.request("GET", f"/api/checkpoints/{checkpoint['id']}/q-histogram?bins=10", server.researcher)
    assert status == 200 and len(hist["edges"]) == 11 and sum(hist["heldout"]["counts"]) == hist["heldout"]["n"] > 0
    labeler = server.add_user("lara", "labeler")
    assert server.request("GET", f"/api/checkpoints/{checkpoint['id']}/values?episode=1", labeler)[0] == 403
    assert server.request("GET", f"/api/checkpoints/{checkpoint['id']}/values?episode=99999",
                          server.researcher)[0] == 404


def test_ab_evaluation_is_blinded_and_scored(server):
    iql = server.request("GET", "/api/checkpoints", server.researcher)[1][0]["id"]
    post_job(server, train_params(20, algo="awac"))
    vbt(server.data_dir, "worker", "--once")
    awac = server.request("GET", "/api/checkpoints", server.researcher)[1][-1]
    assert awac["algo"] == "awac"
    job = post_job(server, {"kind": "evaluate", "checkpoint_ids": [iql, awac["id"]], "episodes": 4})
    vbt(server.data_dir, "worker", "--once")
    status, results = server.request("GET", f"/api/evaluations/{job['id']}", server.researcher)
    assert status == 200 and results["status"] == "done" and results["progress"] == 1
    assert sum(r["episodes"] for r in results["results"]) == 4
    assert all(r["labeled"] == 0 and r["success_rate"] is None for r in results["results"])
    with open_store(server.database_url)() as session:
        ran = session.execute(select(EvaluationEpisode.episode_id, EvaluationEpisode.checkpoint_id, Episode.success)
                              .join(Episode, Episode.id == EvaluationEpisode.episode_id)
                              .where(EvaluationEpisode.job_id == job["id"])).all()
    by_checkpoint = {c: [(e, s) for e, c2, s in ran if c2 == c] for c in {c for _, c, _ in ran}}
    biggest = max(by_checkpoint.values(), key=len)
    verdict = {e: e != biggest[0][0] for e, _, _ in ran}  # one failure in the largest group: a split
    voters = [server.add_user(f"voter{i}", "labeler") for i in range(3)]
    for voter in voters:
        while True:
            status, body = server.request("GET", "/api/labels/next", voter)
            assert status == 200 and set(body) == NEXT_KEYS and set(body["tally"]) == TALLY_KEYS, body
            if body["item"] is None:
                break
            assert set(body["item"]) == ITEM_KEYS, body["item"]
            with open_store(server.database_url)() as session:  # what the labeler never learns
                episode = session.scalar(select(LabelRequest.episode_id).where(LabelRequest.key == body["item"]["key"]))
            assert server.request("GET", f"/api/episodes/{episode}", voter)[0] in (403, 404)
            assert server.vote(voter, body["item"]["key"], verdict.get(episode, True))[0] == 201
    assert server.request("GET", f"/api/evaluations/{job['id']}", voters[0])[0] == 403
    results = server.request("GET", f"/api/evaluations/{job['id']}", server.researcher)[1]["results"]
    assert sum(r["labeled"] for r in results) == 4
    assert {r["checkpoint_id"] for r in results} == set(by_checkpoint)  # one row per checkpoint, never pooled
    for row in results:
        checkpoint = row["checkpoint_id"]
        assert (row["dataset"], row["dataset_version"], row["seed"], row["beta"]) == ("d", 1, 0, 10.0)
        assert row["algo"] == ("iql" if checkpoint == iql else "awac") and row["step"] == (400 if checkpoint == iql else 20)
        labels = [verdict[e] for e, _ in by_checkpoint[checkpoint]]
        p, n = np.mean(labels), len(labels)
        assert row["success_rate"] == pytest.approx(p) and row["success_se"] == pytest.approx(np.sqrt(p * (1 - p) / n))
        sim = [bool(s) for _, s in by_checkpoint[checkpoint]]
        assert row["sim_success_rate"] == pytest.approx(np.mean(sim))
        assert row["sim_success_se"] == pytest.approx(np.sqrt(np.mean(sim) * (1 - np.mean(sim)) / n))
    assert any(0 < r["success_rate"] < 1 and r["success_se"] > 0 for r in results), "a split was scored"


def health(server) -> dict:
    status, body = server.request("GET", "/api/health", server.admin_token)
    assert status == 200, body
    return body


def wait_health(server, until, timeout: float = 60) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        body = health(server)
        if until(body):
            return body
        time.sleep(0.2)
    raise AssertionError(f"health never got there: {body}")


def test_health_names_the_live_workers_and_queued_kinds_nobody_takes(server):
    job = post_job(server, {**train_params(5), "seed": 9})
    assert wait_health(server, lambda h: not h["workers"])["status"] == "degraded"
    assert health(server)["unserved"] == ["train"] and health(server)["queued"] == 1
    cpu_box = start_worker(server, "--kinds", "evaluate")
    try:
        body = wait_health(server, lambda h: h["workers"])
        assert [w["kinds"] for w in body["workers"]] == [["evaluate"]] and body["workers"][0]["job_id"] is None
        assert body["status"] == "degraded" and body["unserved"] == ["train"], "an evaluate-only worker takes no training"
        time.sleep(1.5)
        assert server.request("GET", f"/api/jobs/{job['id']}", server.researcher)[1]["status"] == "queued"
        bad = subprocess.run([sys.executable, "-m", "app.cli", "worker", "--kinds", "train,dance"],
                             env=server_env(server), capture_output=True, text=True, timeout=60)
        assert bad.returncode != 0 and "dance" in bad.stderr
    finally:
        cpu_box.terminate()
        cpu_box.wait(timeout=30)
    assert wait_health(server, lambda h: not h["workers"])["workers"] == [], "a stopped worker removes its row"
    gpu_box = start_worker(server, "--kinds", "train", "--once")
    assert gpu_box.wait(timeout=120) == 0
    assert server.request("GET", f"/api/jobs/{job['id']}", server.researcher)[1]["status"] == "done"
    assert health(server) | {"workers": []} == {"status": "ok", "database": TEST_STORE, "workers": [], "queued": 0,
                                                  "unserved": []}
