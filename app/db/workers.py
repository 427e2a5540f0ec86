"""Live workers in the database: a row per `vbt worker`, heartbeat with its current job, so
the API can report who is working and the queue's depth (/api/health)."""

from __future__ import annotations

from datetime import timedelta

from sqlalchemy import delete, func, select, update
from sqlalchemy.orm import Session, sessionmaker

from app.db.models import Job, Worker, as_utc, utcnow


def register(sessions: sessionmaker[Session], tag: str, kinds: list[str]) -> None:
    with sessions.begin() as session:
        session.execute(delete(Worker).where(Worker.tag == tag))  # a reused pid's stale row
        session.add(Worker(tag=tag, kinds=list(kinds)))


def beat(sessions: sessionmaker[Session], tag: str, job_id: int | None) -> None:
    with sessions.begin() as session:
        session.execute(update(Worker).where(Worker.tag == tag).values(heartbeat_at=utcnow(), job_id=job_id))


def deregister(sessions: sessionmaker[Session], tag: str) -> None:
    with sessions.begin() as session:
        session.execute(delete(Worker).where(Worker.tag == tag))


def worker_report(session: Session, timeout_s: float) -> dict:
    """{"workers": the live ones (heartbeat within `timeout_s`), "queued": jobs waiting,
    "unserved": queued kinds no live worker takes}."""
    now = utcnow()
    live = session.scalars(select(Worker).where(Worker.heartbeat_at >= now - timedelta(seconds=timeout_s))
                           .order_by(Worker.started_at)).all()
    queued = dict(session.execute(select(Job.kind, func.count()).where(Job.status == "queued").group_by(Job.kind)).all())
    taken = {kind for worker in live for kind in worker.kinds}
    return {"workers": [{"tag": w.tag, "kinds": w.kinds, "job_id": w.job_id,
                         "heartbeat_age_s": round((now - as_utc(w.heartbeat_at)).total_seconds(), 1)} for w in live],
            "queued": sum(queued.values()), "unserved": sorted(k for k in queued if k not in taken)}
