"""Claims on an A/B evaluation's rollouts: the unit that evaluate-workers share. A worker takes
the lowest index that is neither stored (an EvaluationEpisode row) nor held by a live claim;
two racing for one index both try to insert its claim and one wins, on SQLite and PostgreSQL
alike. Scene and policy depend on the index alone, so who plays what never changes a result."""

from __future__ import annotations

from datetime import timedelta

from sqlalchemy import func, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from app.db.models import EvaluationEpisode, Job, RolloutClaim, utcnow
from app.settings import Settings


def claim_timeout_s(settings: Settings) -> float:
    """How long a rollout claim holds: a rollout takes seconds, its first one the policy's
    compile as well; five job heartbeat timeouts leave room for both."""
    return 5 * settings.worker_timeout_s


def stored(session: Session, job_id: int) -> int:
    return session.scalar(select(func.count()).select_from(EvaluationEpisode).where(EvaluationEpisode.job_id == job_id))


def claim(sessions: sessionmaker[Session], job_id: int, episodes: int, worker: str, timeout_s: float) -> int | None:
    """Claim the lowest free rollout of the job for `worker`; None when every one is stored or
    held by a claim younger than `timeout_s`."""
    stale = utcnow() - timedelta(seconds=timeout_s)
    with sessions.begin() as session:
        done = set(session.scalars(select(EvaluationEpisode.index).where(EvaluationEpisode.job_id == job_id)))
        held = dict(session.execute(select(RolloutClaim.index, RolloutClaim.claimed_at)
                                    .where(RolloutClaim.job_id == job_id)).all())
        for index in range(episodes):
            if index in done:
                continue
            if index not in held:
                try:
                    with session.begin_nested():
                        session.add(RolloutClaim(job_id=job_id, index=index, worker=worker))
                    return index
                except IntegrityError:  # another worker took it a moment ago
                    continue
            taken = session.execute(
                update(RolloutClaim).where(RolloutClaim.job_id == job_id, RolloutClaim.index == index,
                                           RolloutClaim.claimed_at < stale)
                .values(worker=worker, claimed_at=utcnow())).rowcount
            if taken:
                return index
    return None


def still_mine(sessions: sessionmaker[Session], job_id: int, index: int, worker: str) -> bool:
    """Whether `worker` still holds rollout `index` (not retaken after its claim went stale)."""
    with sessions() as session:
        return session.scalar(select(RolloutClaim.worker).where(RolloutClaim.job_id == job_id,
                                                                RolloutClaim.index == index)) == worker


def joinable(sessions: sessionmaker[Session], timeout_s: float) -> Job | None:
    """The oldest running evaluation with a rollout free to claim: another worker may help."""
    stale = utcnow() - timedelta(seconds=timeout_s)
    with sessions() as session:
        for job in session.scalars(select(Job).where(Job.kind == "evaluate", Job.status == "running").order_by(Job.id)):
            busy = (select(EvaluationEpisode.index).where(EvaluationEpisode.job_id == job.id)
                    .union(select(RolloutClaim.index).where(RolloutClaim.job_id == job.id,
                                                            RolloutClaim.claimed_at >= stale)))
            if session.scalar(select(func.count()).select_from(busy.subquery())) < int(job.params["episodes"]):
                return job
    return None
