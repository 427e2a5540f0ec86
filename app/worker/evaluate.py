"""The `evaluate` job: the A/B rollouts of app.services.evaluation, reporting progress; and
helping: an idle evaluate-worker plays rollouts of a job another worker owns."""

from __future__ import annotations

from sqlalchemy.orm import Session, sessionmaker

from app.db import rollouts
from app.db.models import Job
from app.services.evaluation import run_evaluation
from app.settings import Settings
from app.worker.context import JobContext, JobLost


def evaluate_job(ctx: JobContext) -> None:
    run_evaluation(ctx.sessions, ctx.job.id, ctx.job.params, on_progress=lambda share: ctx.report(progress=share),
                   check=ctx.check, worker=ctx.job.worker, claim_timeout_s=rollouts.claim_timeout_s(ctx.settings),
                   batch=ctx.settings.evaluate_batch)


def help_evaluate(sessions: sessionmaker[Session], settings: Settings, job: Job, worker: str) -> int:
    """An idle evaluate-worker plays free rollouts of `job`, a running evaluation another
    worker owns (rollouts.joinable); returns the job's id."""

    def check() -> None:
        with sessions() as session:
            if session.get(Job, job.id).status != "running":
                raise JobLost(f"job {job.id}: no longer running")

    try:
        run_evaluation(sessions, job.id, job.params, on_progress=lambda share: None, check=check, worker=worker,
                       wait=False, claim_timeout_s=rollouts.claim_timeout_s(settings), batch=settings.evaluate_batch)
    except JobLost:
        pass
    return job.id
