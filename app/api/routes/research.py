"""What the research page needs besides values: a dataset's episodes by split (researchers
only). Frames come from /episodes/{id}/frames, whose visibility rules are the episodes'."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Query, status

from app.api.deps import MAX_ID, ResearcherUser, SessionDep
from app.api.schemas import ResearchEpisode, Split
from app.db.queries import dataset_split_episodes, get_dataset

router = APIRouter(prefix="/research", tags=["research"])


@router.get("/datasets/{name}/episodes", response_model=list[ResearchEpisode])
def dataset_episodes(name: str, session: SessionDep, _: ResearcherUser,
                     version: int | None = Query(None, ge=1, le=MAX_ID), split: Split | None = Query(None)):
    try:
        dataset = get_dataset(session, name, version)
    except LookupError as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error).strip("'\"")) from None
    return dataset_split_episodes(session, dataset.id, split)
