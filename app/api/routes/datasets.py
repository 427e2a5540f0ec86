"""Datasets for researchers: every version, a preview of one before it is drawn, drawing it,
one version in full, and its export as LeRobot
v3.0 (a zip of the dataset folder) or robomimic HDF5, streamed from the file the first
request for that version, split and format wrote (app/services/export.py)."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, HTTPException, Query, Request, Response, status
from fastapi.responses import FileResponse
from sqlalchemy.exc import IntegrityError

from app.api.deps import MAX_ID, DatasetName, PageDep, ResearcherUser, SessionDep
from app.api.schemas import DatasetCreate, DatasetDetail, DatasetOut, DatasetPreview, DatasetRequest
from app.db.datasets import create_dataset, dataset_members, preview_dataset
from app.db.queries import get_dataset, list_datasets
from app.services.export import EXPORT_SPLITS, FORMATS, ExportRequest, cached_export

router = APIRouter(prefix="/datasets", tags=["datasets"])
MEDIA_TYPES = {"lerobot": "application/zip", "robomimic": "application/x-hdf5"}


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


@router.get("/{name}/export", response_class=FileResponse,
            responses={200: {"content": {media: {} for media in MEDIA_TYPES.values()}}})
def export(name: DatasetName, request: Request, _: ResearcherUser,
           format_: Literal[*FORMATS] = Query(alias="format", description="; ".join(f"{k}: {v}" for k, v in FORMATS.items())),
           split: Literal[*EXPORT_SPLITS] = Query("all"),
           version: int | None = Query(None, ge=1, le=MAX_ID, description="default: the latest"),
           video: bool = Query(False, description="lerobot only: an mp4 per camera instead of PNG images")):
    try:
        path = cached_export(request.app.state.sessions, ExportRequest(name, format_, split, version, video))
    except LookupError as error:
        raise _not_found(error) from None
    except ValueError as error:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_ENTITY, str(error)) from None
    return FileResponse(path, media_type=MEDIA_TYPES[format_], filename=path.name)
