"""Jobs for the worker: start training or an A/B evaluation, watch, cancel (researchers)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from fastapi import APIRouter, HTTPException, Query, Response, status

from app.api.deps import DbId, PageDep, ResearcherUser, SessionDep
from app.api.schemas import JobIn, JobKind, JobOut, StudyOut
from app.artifacts import artifact_store
from app.db import jobs
from app.db.models import Job
from app.services.jobs import submit_job
from vbt_core.study.folder import FILES, read_study, study_key, study_name

router = APIRouter(prefix="/jobs", tags=["jobs"])


def _unprocessable(message: str) -> HTTPException:
    return HTTPException(status.HTTP_422_UNPROCESSABLE_ENTITY, message)


@router.post("", response_model=JobOut, status_code=status.HTTP_201_CREATED)
def create(body: JobIn, session: SessionDep, user: ResearcherUser):
    """Queue a job: 404 when what it names (dataset, checkpoints, episode) is not stored, 422
    when its values cannot go together: a train job's `net.blocks` as a list needs one count per
    stage of `net.channels`, `net.image_size` at least 2 to the number of stages (and even with
    the patch stem), and BC a dataset with no failure in it; an analyze job's checkpoint must
    learn a Q and its step lie in the episode."""
    try:
        job = submit_job(session, body.kind, body.model_dump(exclude={"kind"}, exclude_none=True), user.id)
    except LookupError as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error).strip("'\"")) from None
    except ValueError as error:
        raise _unprocessable(str(error)) from None
    session.commit()
    return job


@router.get("", response_model=list[JobOut])
def list_(session: SessionDep, _: ResearcherUser, page: PageDep, response: Response,
          kind: JobKind | None = Query(None)):
    """The newest jobs first, a page at a time."""
    response.headers["X-Total-Count"] = str(jobs.count_jobs(session, kind))
    return [JobOut.listed(j) for j in jobs.list_jobs(session, kind, page.limit, page.offset)]


@router.get("/{job_id}", response_model=JobOut)
def get(job_id: DbId, session: SessionDep, _: ResearcherUser):
    job = session.get(Job, job_id)
    if job is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"job {job_id}: not found")
    return job


@router.post("/{job_id}/cancel", response_model=JobOut)
def cancel(job_id: DbId, session: SessionDep, user: ResearcherUser):
    job = jobs.cancel(session, job_id, by=user)
    if job is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"job {job_id}: not found")
    session.commit()
    return job


def _study(session, job_id: int) -> tuple[Job, str]:
    """The reproduce job and its study's key in the artifact store."""
    job = session.get(Job, job_id)
    if job is None or job.kind != "reproduce":
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"job {job_id}: no such reproduce job")
    params = job.params
    return job, study_key(study_name(params["scale"], params["seeds"], params["seed"]))


@router.get("/{job_id}/study", response_model=StudyOut)
def study(job_id: DbId, session: SessionDep, _: ResearcherUser):
    """A reproduce job's study: the stages done, and the paper's claims once reported."""
    job, key = _study(session, job_id)
    store = artifact_store()
    found = read_study(lambda name: store.read(f"{key}/{name}"), lambda name: store.exists(f"{key}/{name}"))
    return {"job_id": job.id, "scale": job.params["scale"], "seeds": job.params["seeds"], **found}


@router.get("/{job_id}/study/{name}", response_class=Response,
            responses={200: {"content": {"image/png": {}, "text/markdown": {}, "application/json": {}}}})
def study_file(job_id: DbId, name: Literal[*FILES], session: SessionDep, _: ResearcherUser):
    """One file of the study's folder: REPORT.md, results.json or a figure."""
    _, key = _study(session, job_id)
    data = artifact_store().read(f"{key}/{name}")
    if data is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"{name}: not written yet")
    media = {".png": "image/png", ".md": "text/markdown", ".json": "application/json"}[Path(name).suffix]
    return Response(data, media_type=media)
