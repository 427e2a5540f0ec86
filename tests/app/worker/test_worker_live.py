"""The worker for real: `vbt serve --no-worker` on a seeded SQLite store, `vbt worker`
subprocesses (one killed with SIGKILL mid-training), and the REST API over what they made."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

from tests.app.worker.seed import seed_store, train_params, vbt
from tests.conftest import server_env, start_server

BLINDED = ("checkpoint", "policy", "algo", "dataset", "iql", "awac", "protocol", "evaluation", "success\":")


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("worker")
    seed_store(root / "vbt-data")
    live = start_server(root, "--no-worker")
    live.researcher = live.add_user("rita", "researcher")
    yield live
    live.stop()


def start_worker(server, *args: str) -> subprocess.Popen:
    log = open(server.data_dir.parent / f"worker-{time.monotonic_ns()}.log", "w")
    return subprocess.Popen([sys.executable, "-m", "app.cli", "worker", "--heartbeat", "0.3", "--timeout", "2",
                             *args], cwd=server.data_dir.parent, env=server_env(server), stdout=log,
                            stderr=subprocess.STDOUT)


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
    assert status == 422 and "nope" in body["detail"]
    status, body = server.request("POST", "/api/jobs", server.researcher, {**train_params(5), "algo": "ppo"})
    assert status == 422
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
    job = post_job(server, {**train_params(100_000), "seed": 5})
    worker = start_worker(server)
    try:
        wait_job(server, job["id"], lambda j: j["progress"] > 0)
        status, cancelled = server.request("POST", f"/api/jobs/{job['id']}/cancel", server.researcher)
        assert status == 200 and cancelled["status"] == "cancelled"
        time.sleep(1.5)
        after = server.request("GET", f"/api/jobs/{job['id']}", server.researcher)[1]
        assert after["status"] == "cancelled" and after["progress"] < 0.01
        listed = server.request("GET", "/api/jobs", server.researcher)[1]
        assert [j["status"] for j in listed if j["id"] == job["id"]] == ["cancelled"]
    finally:
        worker.terminate()
        worker.wait(timeout=30)


def test_values_one_per_step_with_key_events(server):
    checkpoint = server.request("GET", "/api/checkpoints", server.researcher)[1][0]
    heldout = server.request("GET", "/api/research/datasets/d/episodes?split=heldout", server.researcher)[1]
    assert heldout
    for episode in heldout:
        status, values = server.request("GET", f"/api/checkpoints/{checkpoint['id']}/values?episode={episode['id']}",
                                        server.researcher)
        assert status == 200, values
        stored = server.request("GET", f"/api/episodes/{episode['id']}", server.researcher)[1]
        assert len(values["q"]) == len(values["v"]) == values["num_steps"] == stored["num_steps"]
        assert values["key_events"] == stored["key_events"]
    assert {e["kind"] for e in stored["key_events"]} >= {"missed_grasp", "recovery_open", "successful_grasp"}
    status, summary = server.request("GET", f"/api/checkpoints/{checkpoint['id']}/key-steps", server.researcher)
    assert status == 200 and summary["episodes"] == len(heldout)
    assert summary["key_steps"]["missed_grasp"]["q"]["n"] >= len(heldout)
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
    job = post_job(server, {"kind": "evaluate", "checkpoint_ids": [iql, awac["id"]], "episodes": 3})
    vbt(server.data_dir, "worker", "--once")
    status, results = server.request("GET", f"/api/evaluations/{job['id']}", server.researcher)
    assert status == 200 and results["status"] == "done" and results["progress"] == 1
    assert sum(r["episodes"] for r in results["results"]) == 3
    assert all(r["labeled"] == 0 and r["success_rate"] is None for r in results["results"])
    voters = [server.add_user(f"voter{i}", "labeler") for i in range(3)]
    for voter in voters:
        while True:
            status, item = server.request("GET", "/api/labels/next", voter)
            assert status == 200
            if item.get("item") is None:
                break
            text = str(item).lower()
            assert not any(word in text for word in BLINDED), item
            episode = item["item"]["episode_id"]
            assert server.request("GET", f"/api/episodes/{episode}", voter)[0] in (403, 404)
            assert server.request("POST", f"/api/episodes/{episode}/votes", voter, {"success": True})[0] == 201
    assert server.request("GET", f"/api/evaluations/{job['id']}", voters[0])[0] == 403
    results = server.request("GET", f"/api/evaluations/{job['id']}", server.researcher)[1]["results"]
    assert sum(r["labeled"] for r in results) == 3
    assert all(r["success_rate"] == 1.0 and r["sim_success_rate"] is not None for r in results)
