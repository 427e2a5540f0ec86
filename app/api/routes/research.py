"""What the research page needs besides values: a dataset's episodes by split, and any
episode's frames (researchers only; labelers see frames only through their blinded queue)."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, HTTPException, Path, Query, Response, status

from app.api.deps import DbId, MAX_ID, ResearcherUser, SessionDep
from app.api.schemas import ResearchEpisode, Split
from app.db.models import CAMERAS
from app.db.queries import dataset_split_episodes, frame_png, get_dataset

router = APIRouter(prefix="/research", tags=["research"])


@router.get("/datasets/{name}/episodes", response_model=list[ResearchEpisode])
def dataset_episodes(name: str, session: SessionDep, _: ResearcherUser,
                     version: int | None = Query(None, ge=1, le=MAX_ID), split: Split | None = Query(None)):
    try:
        dataset = get_dataset(session, name, version)
    except LookupError as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error).strip("'\"")) from None
    return dataset_split_episodes(session, dataset.id, split)


@router.get("/episodes/{episode_id}/frames/{index}/{camera}", response_class=Response,
            responses={200: {"content": {"image/png": {}}}})
def frame(episode_id: DbId, session: SessionDep, _: ResearcherUser, index: int = Path(ge=0, le=MAX_ID),
          camera: Literal[*CAMERAS] = Path()) -> Response:
    png = frame_png(session, episode_id, index, camera)
    if png is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"episode {episode_id}: no frame {index}")
    return Response(png, media_type="image/png", headers={"Cache-Control": "private, max-age=3600"})
