"""A/B evaluation results (researchers only: labelers never learn which policy ran)."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, status

from app.api.deps import DbId, ResearcherUser, SessionDep
from app.api.schemas import EvaluationResults
from app.db.evaluations import evaluation_results
from app.db.models import Job

router = APIRouter(prefix="/evaluations", tags=["evaluations"])


@router.get("/{job_id}", response_model=EvaluationResults)
def results(job_id: DbId, session: SessionDep, _: ResearcherUser):
    job = session.get(Job, job_id)
    if job is None or job.kind != "evaluate":
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"evaluation job {job_id}: not found")
    return {"job_id": job.id, "status": job.status, "progress": job.progress,
            "episodes": job.params["episodes"], "results": evaluation_results(session, job.id)}
