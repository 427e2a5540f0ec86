"""The `success` job: services.success under this worker's claim."""

from __future__ import annotations

from app.services.success import train_success_model
from app.worker.context import JobContext


def success_job(ctx: JobContext) -> None:
    ctx.check()
    train_success_model(ctx.sessions, ctx.settings.data_dir, ctx.job, ctx.report)
