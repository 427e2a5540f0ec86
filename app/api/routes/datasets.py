"""Datasets for researchers: every version, a preview of one before it is drawn, drawing it,
one version in full, and its export as LeRobot v3.0 (a zip of the dataset folder) or
robomimic HDF5: a job a worker writes into the artifact store (app/services/export.py), whose
file routes/exports.py serves."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Query, Response, status
from sqlalchemy.exc import IntegrityError

from app.api.deps import MAX_ID, DatasetName, DbId, PageDep, ResearcherUser, SessionDep
from app.api.routes.exports import export_out
from app.api.schemas import DatasetCreate, DatasetDetail, DatasetOut, DatasetPreview, DatasetRequest, ExportIn, ExportOut
from app.db.datasets import create_dataset, dataset_members, preview_dataset
from app.db.models import Job
from app.db.queries import get_dataset, list_datasets
from app.services.jobs import request_export

router = APIRouter(prefix="/datasets", tags=["datasets"])


def _not_found(error: LookupError) -> HTTPException:
    return HTTPException(status.HTTP_404_NOT_FOUND, str(error))


@router.get("", response_model=list[DatasetOut])
def datasets(session: SessionDep, _: ResearcherUser, page: PageDep, response: Response):
    """Every version of every dataset, by name then version."""
    return page.of(response, list_datasets(session))


@router.post("/preview", response_model=DatasetPreview)
def preview(body: DatasetRequest, session: SessionDep, _: ResearcherUser):
    """What a dataset drawn this way would hold, and what the store lacks for it; creates nothing."""
    return preview_dataset(session, **body.model_dump())


@router.post("", response_model=DatasetOut, status_code=status.HTTP_201_CREATED)
def create(body: DatasetCreate, session: SessionDep, _: ResearcherUser):
    """The next version of dataset `name`, drawn as asked; 409 when the store cannot meet it."""
    request = body.model_dump()
    try:
        dataset = create_dataset(session, request.pop("name"), **request)
        session.commit()
    except ValueError as error:
        raise HTTPException(status.HTTP_409_CONFLICT, str(error)) from None
    except IntegrityError:  # another request drew the same version a moment ago
        raise HTTPException(status.HTTP_409_CONFLICT, f"name: {body.name!r} got a new version meanwhile; "
                                                      "ask again") from None
    return dataset


@router.get("/{name}", response_model=DatasetDetail)
def dataset(name: DatasetName, session: SessionDep, _: ResearcherUser, page: PageDep, response: Response,
            version: int | None = Query(None, ge=1, le=MAX_ID, description="default: the latest")):
    """One version, with a page of its episodes (X-Total-Count: all of them)."""
    try:
        found = get_dataset(session, name, version)
    except LookupError as error:
        raise _not_found(error) from None
    return {**DatasetOut.model_validate(found).model_dump(), "episodes": page.of(response, dataset_members(session, found))}


@router.post("/{name}/exports", response_model=ExportOut, status_code=status.HTTP_202_ACCEPTED,
             responses={200: {"model": ExportOut, "description": "the same export asked for before (queued, "
                                                                 "running or done), reused"}})
def create_export(name: DatasetName, body: ExportIn, session: SessionDep, user: ResearcherUser, response: Response):
    """Queue the export for a worker to write into the artifact store (202), or the same one
    asked for before (200); poll `GET .../exports/{id}` for its progress and then its link."""
    try:
        job, created = request_export(session, {**body.model_dump(), "dataset": name}, user.id)
    except LookupError as error:
        raise _not_found(error) from None
    except ValueError as error:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_ENTITY, str(error)) from None
    session.commit()
    if not created:
        response.status_code = status.HTTP_200_OK
    return export_out(job)


@router.get("/{name}/exports/{export_id}", response_model=ExportOut)
def get_export(name: DatasetName, export_id: DbId, session: SessionDep, _: ResearcherUser):
    job = session.get(Job, export_id)
    if job is None or job.kind != "export" or job.params["dataset"] != name:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"export {export_id}: no export of dataset {name!r}")
    return export_out(job)
