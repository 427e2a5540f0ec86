"""Rollout claims under racing workers, on the suite's store: every rollout of a job is claimed by exactly one worker, and a stale claim is
taken over once."""

from __future__ import annotations

import threading
from datetime import timedelta

from sqlalchemy import update

from app.db import rollouts
from app.db.jobs import create_job
from app.db.migrate import open_store
from app.db.models import RolloutClaim, utcnow

EPISODES = 40


def test_racing_workers_claim_each_rollout_once(store_url):
    sessions = open_store(store_url)
    with sessions.begin() as session:
        job_id = create_job(session, "evaluate", {"checkpoint_ids": [1], "episodes": EPISODES, "seed": 0,
                                                  "base_seed": 0}).id
    claimed: dict[str, list[int]] = {f"w{i}": [] for i in range(6)}
    barrier = threading.Barrier(len(claimed))

    def work(worker: str) -> None:
        barrier.wait()
        while (index := rollouts.claim(sessions, job_id, EPISODES, worker, timeout_s=60)) is not None:
            claimed[worker].append(index)

    threads = [threading.Thread(target=work, args=(w,)) for w in claimed]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    every = sorted(i for indices in claimed.values() for i in indices)
    assert every == list(range(EPISODES)), "each rollout claimed exactly once"
    assert sum(bool(indices) for indices in claimed.values()) > 1, "the work was shared"

    dead = max(claimed, key=lambda worker: len(claimed[worker]))
    with sessions.begin() as session:  # it died: its claims go stale
        session.execute(update(RolloutClaim).where(RolloutClaim.worker == dead)
                        .values(claimed_at=utcnow() - timedelta(seconds=120)))
    retaken = []
    while (index := rollouts.claim(sessions, job_id, EPISODES, "heir", timeout_s=60)) is not None:
        retaken.append(index)
    assert sorted(retaken) == sorted(claimed[dead]) and retaken
    assert rollouts.claim(sessions, job_id, EPISODES, "late", timeout_s=60) is None
    sessions.kw["bind"].dispose()
