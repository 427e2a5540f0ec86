"""The `reproduce` job: `vbt reproduce` run by a worker, in the study folder the command line
uses for the same settings (so either resumes the other's), its stages as progress. The
folder's files go to the artifact store as each stage begins and when the study ends, where
the API reads them and where a worker on another machine picks the study up."""

from __future__ import annotations

import os

from app.artifacts import artifact_store
from app.services.reproduce import STAGES, Study
from app.worker.context import JobContext
from vbt_core.study import SCALES
from vbt_core.study.folder import SYNCED, study_folder, study_key


def reproduce_job(ctx: JobContext) -> None:
    params, settings = ctx.job.params, ctx.settings
    scale = SCALES[params["scale"]] if params["seeds"] is None else SCALES[params["scale"]].with_seeds(params["seeds"])
    stages: dict[str, dict] = {}
    out = study_folder(settings.data_dir, scale.name, params["seeds"], params["seed"])
    store, key = artifact_store(settings), study_key(out)
    store.pull_folder(key, out, SYNCED)

    def on_progress(stage: str, share: float, message: str) -> None:
        if stage not in stages:
            store.push_folder(out, key, SYNCED)
        stages[stage] = {"stage": stage, "share": share, "message": message}
        ctx.report(progress=(STAGES.index(stage) + share) / len(STAGES), metrics=list(stages.values()))

    Study(settings.database_url, settings.data_dir, scale, out, seed=params["seed"],
          workers=os.cpu_count() or 1, on_progress=on_progress).run()
    store.push_folder(out, key, SYNCED)
