"""The `evaluate` job: the A/B rollouts of app.services.evaluation, reporting progress."""

from __future__ import annotations

from app.services.evaluation import run_evaluation
from app.worker.context import JobContext


def evaluate_job(ctx: JobContext) -> None:
    run_evaluation(ctx.sessions, ctx.job.id, ctx.job.params,
                   on_progress=lambda share: ctx.report(progress=share), check=ctx.check)
