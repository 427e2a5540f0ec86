"""What the research pages need besides values: a dataset's episodes by split, and where the
collected data is thin (researchers only). Frames come from /episodes/{id}/frames, whose
visibility rules are the episodes'."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, HTTPException, Query, Response, status

from app.api.deps import MAX_ID, DatasetName, PageDep, ResearcherUser, SessionDep
from app.api.schemas import Coverage, ResearchEpisode, Split
from app.db.models import PROTOCOLS
from app.db.queries import dataset_split_episodes, get_dataset
from app.services.coverage import coverage

router = APIRouter(prefix="/research", tags=["research"])


@router.get("/datasets/{name}/episodes", response_model=list[ResearchEpisode])
def dataset_episodes(name: DatasetName, session: SessionDep, _: ResearcherUser, page: PageDep, response: Response,
                     version: int | None = Query(None, ge=1, le=MAX_ID), split: Split | None = Query(None)):
    """A page of the dataset's episodes (of one split), by id."""
    try:
        dataset = get_dataset(session, name, version)
    except LookupError as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error).strip("'\"")) from None
    return page.of(response, dataset_split_episodes(session, dataset.id, split))


@router.get("/coverage", response_model=Coverage)
def data_coverage(session: SessionDep, _: ResearcherUser,
                  protocol: list[Literal[*PROTOCOLS]] = Query(default=[], description="only these (default: all)")):
    """Where the collected data is thin: grasps in the shirt's frame, folds and distractor
    counts seen and their success rates, and the scene kinds seen least."""
    return coverage(session, protocol or None)
