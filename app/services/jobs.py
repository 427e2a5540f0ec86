"""Job submission: a request's values checked against the store and turned into the
parameters the worker reads, or LookupError / ValueError naming the field (nothing stored)."""

from __future__ import annotations

import secrets
from collections.abc import Callable
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.db.jobs import create_job
from app.db.models import Checkpoint, Episode, Job
from app.db.queries import get_dataset
from app.services.evaluation import assignment
from app.services.export import ExportRequest, plan_export
from app.services.training import check_trainable, train_config
from vbt_core.learn.algorithms import ALGORITHMS
from vbt_core.learn.success_model import SuccessConfig
from vbt_core.study.plan import SCALES


def train_params(session: Session, values: dict[str, Any]) -> dict:
    """{"dataset", "version" (resolved: a job trains what was asked for), "config" (the whole
    TrainConfig, TrainConfig.from_dict reads it back)}; the other values are TrainConfig fields."""
    values = dict(values)
    found = get_dataset(session, values.pop("dataset"), values.pop("version", None))
    config = train_config(values)
    check_trainable(session, found, config)
    return {"dataset": found.name, "version": found.version, "config": config.to_dict()}


def evaluate_params(session: Session, values: dict[str, Any]) -> dict:
    """The request's values, its checkpoints checked and deduplicated, with the seeds drawn."""
    ids = sorted(set(values["checkpoint_ids"]))
    found = set(session.scalars(select(Checkpoint.id).where(Checkpoint.id.in_(ids))))
    missing = [i for i in ids if i not in found]
    if missing:
        raise LookupError(f"checkpoint_ids: no checkpoints {missing}")
    # Fresh random scenes, and a random assignment stored whole: nothing a labeler could derive
    # which policy played a rollout from (a seed given in `values` fixes it, for tests).
    values = {"seed": secrets.randbits(31), "base_seed": secrets.randbits(31), **values, "checkpoint_ids": ids}
    return {**values, "assignment": assignment(values["seed"], len(ids), values["episodes"]).tolist()}


def reproduce_params(session: Session, values: dict[str, Any]) -> dict:
    """{"scale", "seeds" (of every model; None: the scale's own), "seed"}: what `vbt reproduce` takes."""
    scale = values.get("scale", "smoke")
    if scale not in SCALES:
        raise ValueError(f"scale: expected one of {', '.join(SCALES)}, got {scale!r}")
    return {"scale": scale, "seeds": values.get("seeds"), "seed": values.get("seed", 0)}


def analyze_params(session: Session, values: dict[str, Any]) -> dict:
    """A branch from a stored step (services/branch.py): the checkpoint learns a Q, the episode
    is complete and holds the step; the seed drawn if not given."""
    checkpoint = session.get(Checkpoint, values["checkpoint_id"])
    if checkpoint is None:
        raise LookupError(f"checkpoint_id: no checkpoint {values['checkpoint_id']}")
    if not ALGORITHMS[checkpoint.algo].learns_q:
        raise ValueError(f"checkpoint_id: {checkpoint.id} was trained with {checkpoint.algo}, which learns no Q")
    episode = session.get(Episode, values["episode_id"])
    if episode is None or episode.status != "complete":
        raise LookupError(f"episode_id: no complete episode {values['episode_id']}")
    if not 0 <= values["step"] < episode.num_steps:
        raise ValueError(f"step: expected 0..{episode.num_steps - 1} (a step of episode {episode.id}), got {values['step']}")
    return {"analysis": "branch", "seed": secrets.randbits(31), **values}


def success_params(session: Session, values: dict[str, Any]) -> dict:
    """{"steps", "members", "seed"} of the success model (vbt_core/learn/success_model.py),
    checked by its config; decided labels are counted when the job runs (the store may gain
    more)."""
    values = {"seed": 0, **values}
    SuccessConfig(**values)
    return values


def export_params(session: Session, values: dict[str, Any]) -> dict:
    """{"dataset", "version" (resolved), "format", "split", "video", "steps"}: checked as an
    ExportRequest and planned now, so a split with nothing in it is refused, not failed later."""
    request = ExportRequest(values["dataset"], values["format"], values.get("split", "all"), values.get("version"),
                            values.get("video", False))
    plan = plan_export(session, request)
    return {"dataset": plan.dataset.name, "version": plan.dataset.version, "format": request.format,
            "split": request.split, "video": request.video, "steps": plan.steps}


PARAMS: dict[str, Callable[[Session, dict[str, Any]], dict]] = {
    "train": train_params, "evaluate": evaluate_params, "reproduce": reproduce_params, "analyze": analyze_params,
    "success": success_params, "export": export_params}


def submit_job(session: Session, kind: str, values: dict[str, Any], user_id: int | None = None) -> Job:
    return create_job(session, kind, PARAMS[kind](session, values), user_id)


def request_export(session: Session, values: dict[str, Any], user_id: int | None = None) -> tuple[Job, bool]:
    """(job, created): the export job for these values; one asked for before and not failed or
    cancelled (queued, running or done) is reused: an export never changes."""
    params = export_params(session, values)
    for job in session.scalars(select(Job).where(Job.kind == "export", Job.status.in_(("queued", "running", "done")))
                               .order_by(Job.id.desc())):
        if job.params == params:
            return job, False
    return create_job(session, "export", params, user_id), True
