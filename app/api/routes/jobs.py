"""Jobs for the worker: start training or an A/B evaluation, watch, cancel (researchers)."""

from __future__ import annotations

import secrets

from fastapi import APIRouter, HTTPException, Query, status
from sqlalchemy import select

from app.api.deps import ResearcherUser, SessionDep
from app.api.schemas import JobIn, JobOut, TrainJobIn
from app.db import jobs
from app.db.models import JOB_KINDS, Checkpoint, Job
from app.db.queries import get_dataset
from app.services.training import train_config

router = APIRouter(prefix="/jobs", tags=["jobs"])


def _unprocessable(message: str) -> HTTPException:
    return HTTPException(status.HTTP_422_UNPROCESSABLE_ENTITY, message)


def _params(session, body) -> dict:
    """The stored parameters of a valid job; 422 naming what is wrong otherwise."""
    params = body.model_dump(exclude={"kind"}, exclude_none=True)
    if isinstance(body, TrainJobIn):
        try:
            params["version"] = get_dataset(session, body.dataset, body.version).version
            train_config(params)
        except (LookupError, ValueError) as error:
            raise _unprocessable(f"{error}") from None
        return params
    found = set(session.scalars(select(Checkpoint.id).where(Checkpoint.id.in_(body.checkpoint_ids))))
    missing = sorted(set(body.checkpoint_ids) - found)
    if missing:
        raise _unprocessable(f"checkpoint_ids: no checkpoints {missing}")
    params["checkpoint_ids"] = sorted(set(body.checkpoint_ids))
    params.setdefault("seed", secrets.randbits(31))
    params["base_seed"] = secrets.randbits(31)  # fresh scenes, never the training seeds
    return params


@router.post("", response_model=JobOut, status_code=status.HTTP_201_CREATED)
def create(body: JobIn, session: SessionDep, user: ResearcherUser):
    job = jobs.create_job(session, body.kind, _params(session, body), user.id)
    session.commit()
    return jobs.job_to_dict(session, job)


@router.get("", response_model=list[JobOut])
def list_(session: SessionDep, _: ResearcherUser,
          kind: str | None = Query(None, description=f"one of {', '.join(JOB_KINDS)}")):
    if kind is not None and kind not in JOB_KINDS:
        raise _unprocessable(f"kind: expected one of {', '.join(JOB_KINDS)}")
    return [jobs.job_to_dict(session, j, with_metrics=False) for j in jobs.list_jobs(session, kind)]


@router.get("/{job_id}", response_model=JobOut)
def get(job_id: int, session: SessionDep, _: ResearcherUser):
    job = session.get(Job, job_id)
    if job is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"job {job_id}: not found")
    return jobs.job_to_dict(session, job)


@router.post("/{job_id}/cancel", response_model=JobOut)
def cancel(job_id: int, session: SessionDep, _: ResearcherUser):
    job = jobs.cancel(session, job_id)
    if job is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"job {job_id}: not found")
    session.commit()
    return jobs.job_to_dict(session, job)
