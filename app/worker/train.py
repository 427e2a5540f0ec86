"""The `train` job: services.training under this worker's claim (a lost claim stops it at
its next report)."""

from __future__ import annotations

from app.services.training import run_train_job
from app.worker.context import JobContext


def run_training(ctx: JobContext) -> None:
    ctx.check()
    run_train_job(ctx.sessions, ctx.settings.data_dir, ctx.job, ctx.report)
