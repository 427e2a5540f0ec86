"""The `export` job: services.export writes the dataset into the artifact store under this
worker's claim, reporting progress; its one metrics record says where the object is."""

from __future__ import annotations

from app.artifacts import artifact_store
from app.services.export import ExportRequest, export_to_store
from app.worker.context import JobContext


def export_job(ctx: JobContext) -> None:
    ctx.check()
    params = ctx.job.params
    request = ExportRequest(params["dataset"], params["format"], params["split"], params["version"], params["video"])
    written = export_to_store(ctx.sessions, request, artifact_store(ctx.settings),
                              lambda share: ctx.report(progress=share))
    ctx.report(progress=1.0, metrics=[written])
