"""The `success` job: services.success under this worker's claim, its model into the artifact store."""

from __future__ import annotations

from app.artifacts import artifact_store
from app.services.success import train_success_model
from app.worker.context import JobContext


def success_job(ctx: JobContext) -> None:
    ctx.check()
    train_success_model(ctx.sessions, artifact_store(ctx.settings), ctx.job, ctx.report)
