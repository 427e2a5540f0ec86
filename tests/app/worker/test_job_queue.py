"""The job queue on a real database: oldest first, one claimant per job even with several
worker processes racing, heartbeat expiry hands a job over, cancel and failures stick.
On the suite's store (tests/conftest.py): PostgreSQL's racing writers take the SKIP LOCKED path."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest
from sqlalchemy import delete

from app.db import audit, jobs
from app.db.migrate import open_store
from app.db.models import Job
from app.settings import Settings
from app.services.evaluation import assignment
from app.worker.loop import run_job


# A worker process that claims until the queue is empty and prints what it got.
CLAIMER = """
import json, sys
from app.db.jobs import claim, finish
from app.db.migrate import open_store
sessions, got = open_store(sys.argv[1]), []
while (job := claim(sessions, sys.argv[2], 60)) is not None:
    got.append(job.id)
    assert finish(sessions, job, "done")
print(json.dumps(got))
"""


@pytest.fixture
def sessions(store_url):
    factory = open_store(store_url)
    yield factory
    factory.kw["bind"].dispose()


def add_jobs(sessions, n: int) -> list[int]:
    with sessions.begin() as session:
        return [jobs.create_job(session, "train", {"i": i}).id for i in range(n)]


def test_claims_oldest_first_and_nothing_when_empty(sessions):
    first, second = add_jobs(sessions, 2)
    assert jobs.claim(sessions, "w", 30).id == first
    assert jobs.claim(sessions, "w", 30).id == second
    assert jobs.claim(sessions, "w", 30) is None


def test_a_named_job_is_claimed_only_while_it_is_claimable(sessions):
    first, second = add_jobs(sessions, 2)
    assert jobs.claim(sessions, "w", 30, job_id=second).id == second  # not the oldest: the one asked for
    assert jobs.claim(sessions, "v", 30, job_id=second) is None  # held by w's live claim
    assert jobs.claim(sessions, "v", 30).id == first


def test_a_worker_takes_only_its_kinds(sessions):
    with sessions.begin() as session:
        train = jobs.create_job(session, "train", {}).id
        evaluate = jobs.create_job(session, "evaluate", {}).id
    assert jobs.claim(sessions, "cpu", 30, kinds=["evaluate"]).id == evaluate  # not the older train job
    assert jobs.claim(sessions, "cpu", 30, kinds=["evaluate"]) is None
    assert jobs.claim(sessions, "gpu", 30, kinds=["train"]).id == train


def test_a_job_whose_workers_keep_dying_is_failed_after_its_attempts(sessions):
    (job_id,) = add_jobs(sessions, 1)
    for attempt in (1, 2, 3):
        job = jobs.claim(sessions, f"w{attempt}", 0.05, max_attempts=3)
        assert (job.id, job.attempt) == (job_id, attempt)
        time.sleep(0.1)  # the worker dies: its heartbeat goes stale
    assert jobs.claim(sessions, "w4", 0.05, max_attempts=3) is None
    with sessions() as session:
        failed = session.get(Job, job_id)
    assert failed.status == "failed" and failed.attempt == 3
    assert "each of 3 attempts" in failed.error and failed.finished_at is not None


def test_racing_worker_processes_never_share_a_job(sessions, store_url):
    ids = add_jobs(sessions, 40)
    procs = [subprocess.Popen([sys.executable, "-c", CLAIMER, store_url, f"w{i}"], stdout=subprocess.PIPE, text=True)
             for i in range(4)]
    claimed = [json.loads(p.communicate(timeout=120)[0]) for p in procs]
    flat = [i for got in claimed for i in got]
    assert sorted(flat) == ids  # each job exactly once
    with sessions() as session:
        assert {j.status for j in jobs.list_jobs(session)} == {"done"}
        assert {j.attempt for j in jobs.list_jobs(session)} == {1}


def test_expired_heartbeat_hands_the_job_over_and_the_old_claim_is_dead(sessions):
    (job_id,) = add_jobs(sessions, 1)
    old = jobs.claim(sessions, "a", 30)
    assert jobs.claim(sessions, "b", 30) is None  # heartbeat fresh: not claimable
    time.sleep(1.2)
    new = jobs.claim(sessions, "b", 1.0)
    assert (new.id, new.worker, new.attempt) == (job_id, "b", 2)
    assert not jobs.touch(sessions, old, progress=0.9)  # a's late writes match nothing
    assert jobs.touch(sessions, new, progress=0.5)


def test_cancel_queued_and_running(sessions):
    queued, running = add_jobs(sessions, 2)
    with sessions.begin() as session:
        jobs.cancel(session, queued, by=None)
    claimed = jobs.claim(sessions, "w", 30)
    assert claimed.id == running  # the cancelled one is never claimed
    with sessions.begin() as session:
        assert jobs.cancel(session, running, by=None).status == "cancelled"
        assert jobs.cancel(session, running, by=None).status == "cancelled"  # again: nothing to cancel
    assert not jobs.touch(sessions, claimed, progress=0.5)
    assert not jobs.finish(sessions, claimed, "done")
    with sessions() as session:
        assert session.get(Job, running).status == "cancelled"
        trail = [(e.actor_id, e.action, e.target) for e in audit.events(session)]
    assert trail == [(None, "job_cancelled", f"job {running}"), (None, "job_cancelled", f"job {queued}")]


def test_a_failing_job_records_its_error(sessions, tmp_path):
    with sessions.begin() as session:
        session.execute(delete(Job))
        jobs.create_job(session, "train", {"dataset": "nope", "algo": "iql", "steps": 5})
    job = jobs.claim(sessions, "w", 30)
    settings = Settings(database_url="sqlite://", data_dir=tmp_path, worker_heartbeat_s=0.2)

    def boom(ctx):
        raise LookupError("dataset 'nope': not found")

    assert run_job(sessions, settings, job, {"train": boom}) == "failed"
    with sessions() as session:
        stored = session.get(Job, job.id)
        assert stored.status == "failed" and "dataset 'nope'" in stored.error and stored.finished_at


def test_ab_assignment_is_balanced_shuffled_and_seeded():
    picks = assignment(seed=7, num_policies=3, episodes=3001)
    counts = sorted(int((picks == k).sum()) for k in range(3))
    assert counts == [1000, 1000, 1001], counts
    assert 900 < int((picks[:1500] == 0).sum()) + int((picks[1501:] == 1).sum()) < 1100  # not in blocks
    picks = assignment(seed=7, num_policies=3, episodes=3000)
    assert (assignment(7, 3, 3000) == picks).all()  # a re-claimed job makes the same choices
    assert not (assignment(8, 3, 3000) == picks).all()
