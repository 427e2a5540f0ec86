"""The job queue in the database: enqueue, atomic claim, guarded progress writes, cancel.

A claim is one UPDATE whose WHERE re-checks that the job is still claimable, so two workers
racing for the same row cannot both win: SQLite serialises writers, and PostgreSQL re-evaluates
the WHERE on the row version the first claimant committed (the loser matches nothing and tries
the next job). A claimable job is a queued one, or a running one whose heartbeat is older than
the timeout (its worker died). Every later write of the claimant is guarded by
(worker, attempt, status='running'): once a job is cancelled or re-claimed, the old worker's
writes match no row and it stops.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Sequence
from datetime import datetime, timedelta

from sqlalchemy import and_, func, or_, select, update
from sqlalchemy.orm import Session, defer, sessionmaker

from app.db import audit
from app.db.models import JOB_KINDS, Checkpoint, Job, User, utcnow

CLAIM_RETRIES = 5


def worker_tag() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def create_job(session: Session, kind: str, params: dict, user_id: int | None = None) -> Job:
    if kind not in JOB_KINDS:
        raise ValueError(f"kind: expected one of {', '.join(JOB_KINDS)}, got {kind!r}")
    job = Job(kind=kind, status="queued", params=params, progress=0.0, metrics=[], attempt=0,
              created_by=user_id)
    session.add(job)
    session.flush()
    return job


def _claimable(cutoff: datetime):
    return or_(Job.status == "queued", and_(Job.status == "running", Job.heartbeat_at < cutoff))


def give_up_abandoned(session: Session, cutoff: datetime, max_attempts: int) -> None:
    """Fail the running jobs whose worker stopped heartbeating on their last allowed attempt
    (a job that kills every worker that runs it must not take the queue down with it)."""
    session.execute(
        update(Job).where(Job.status == "running", Job.heartbeat_at < cutoff, Job.attempt >= max_attempts)
        .values(status="failed", finished_at=utcnow(),
                error=f"abandoned: its worker stopped heartbeating on each of {max_attempts} attempts "
                      "(killed, or out of memory?); not retried again (VBT_WORKER_MAX_ATTEMPTS)"))


def claim(sessions: sessionmaker[Session], worker: str, timeout_s: float, job_id: int | None = None,
          kinds: Sequence[str] | None = None, max_attempts: int | None = None) -> Job | None:
    """Take the oldest claimable job (or job `job_id`, if it is claimable; of `kinds`, if
    given) for `worker`; None when there is none. With `max_attempts`, an abandoned job that
    has had them all is failed instead. On PostgreSQL the candidate row is locked with SKIP
    LOCKED, so racing workers each take a different job instead of all trying the oldest."""
    for _ in range(CLAIM_RETRIES):
        now = utcnow()
        cutoff = now - timedelta(seconds=timeout_s)
        claimable = _claimable(cutoff)
        if job_id is not None:
            claimable = and_(claimable, Job.id == job_id)
        if kinds is not None:
            claimable = and_(claimable, Job.kind.in_(list(kinds)))
        oldest = (select(Job.id).where(claimable).order_by(Job.id).limit(1)
                  .with_for_update(skip_locked=True).scalar_subquery())
        with sessions.begin() as session:
            if max_attempts is not None:
                give_up_abandoned(session, cutoff, max_attempts)
            claimed = session.scalar(
                update(Job).where(Job.id == oldest, claimable)
                .values(status="running", worker=worker, attempt=Job.attempt + 1, heartbeat_at=now,
                        started_at=func.coalesce(Job.started_at, now))
                .returning(Job.id))
            if claimed is not None:
                return session.get(Job, claimed)
            if session.scalar(select(func.count()).select_from(Job).where(claimable)) == 0:
                return None
    return None


def _ours(job: Job):
    return and_(Job.id == job.id, Job.worker == job.worker, Job.attempt == job.attempt, Job.status == "running")


def touch(sessions: sessionmaker[Session], job: Job, **values) -> bool:
    """Heartbeat (and write `values`) if `job` is still this claim's; False: it was lost."""
    with sessions.begin() as session:
        result = session.execute(update(Job).where(_ours(job)).values(heartbeat_at=utcnow(), **values))
        return result.rowcount == 1


def finish(sessions: sessionmaker[Session], job: Job, status: str, error: str | None = None) -> bool:
    values = {"status": status, "error": error, "finished_at": utcnow()}
    if status == "done":
        values["progress"] = 1.0
    return touch(sessions, job, **values)


def cancel(session: Session, job_id: int, by: User | None) -> Job | None:
    """Cancel a queued or running job (a running worker notices at its next write); audited
    when it was still live."""
    job = session.get(Job, job_id)
    if job is None:
        return None
    cancelled = session.execute(update(Job).where(Job.id == job_id, Job.status.in_(("queued", "running")))
                                .values(status="cancelled", finished_at=utcnow())).rowcount
    if cancelled:
        audit.record(session, by, "job_cancelled", f"job {job_id}", kind=job.kind)
    session.flush()
    session.refresh(job)
    return job


def list_jobs(session: Session, kind: str | None = None, limit: int = 100, offset: int = 0) -> list[Job]:
    """The newest jobs first, their metrics not loaded (lists do not show them)."""
    query = select(Job).options(defer(Job.metrics)).order_by(Job.id.desc()).offset(offset).limit(limit)
    if kind is not None:
        query = query.where(Job.kind == kind)
    return list(session.scalars(query))


def count_jobs(session: Session, kind: str | None = None) -> int:
    query = select(func.count(Job.id))
    return session.scalar(query if kind is None else query.where(Job.kind == kind))


def add_checkpoint(session: Session, job_id: int | None, dataset: str, version: int, config: dict,
                   step: int, path: str, artifact: str) -> Checkpoint:
    """The checkpoint row for (path, step) of a run of `config` (TrainConfig.to_dict()),
    created once (a re-run job finds it), loaded from `artifact` (uploaded before)."""
    found = session.scalar(select(Checkpoint).where(Checkpoint.path == path, Checkpoint.step == step))
    if found is None:
        found = Checkpoint(job_id=job_id, dataset=dataset, dataset_version=version, algo=config["algo"],
                           preset=config["preset"], step=step, path=path, config=config)
        session.add(found)
    found.artifact = artifact
    session.flush()
    return found


def list_checkpoints(session: Session) -> list[Checkpoint]:
    return list(session.scalars(select(Checkpoint).order_by(Checkpoint.id)))

