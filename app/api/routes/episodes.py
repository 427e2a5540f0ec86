from typing import Literal

from fastapi import APIRouter, HTTPException, Query, status

from app.api.deps import CurrentUser, DbId, ResearcherUser, SessionDep
from app.api.schemas import EpisodeOut, EpisodeStatus, TrashIn
from app.db import trash
from app.db.models import PROTOCOLS, Episode
from app.db.queries import list_episodes

router = APIRouter(prefix="/episodes", tags=["episodes"])
READERS = ("researcher", "admin")


def _visible(user, episode: Episode) -> bool:
    """Researchers and admins see every episode; operators their own; labelers none (blinded)."""
    return user.role in READERS or (user.role == "operator" and episode.operator_id == user.id)


@router.get("", response_model=list[EpisodeOut])
def episodes(session: SessionDep, user: CurrentUser,
             protocol: Literal[*PROTOCOLS] | None = Query(None),
             status_: EpisodeStatus | None = Query(None, alias="status"),
             trashed: bool = Query(False, description="list the trash instead")):
    if user.role == "labeler":
        raise HTTPException(status.HTTP_403_FORBIDDEN, "labelers see episodes only through the labeling queue")
    found = list_episodes(session, protocol, [status_] if status_ else None, trashed)
    return [e for e in found if _visible(user, e)]


@router.get("/{episode_id}", response_model=EpisodeOut)
def episode(episode_id: DbId, session: SessionDep, user: CurrentUser):
    found = session.get(Episode, episode_id)
    if found is None or not _visible(user, found):
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"episode {episode_id}: not found")
    return found


def _moved(session, move) -> Episode:
    try:
        episode = move()
    except LookupError as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error).strip("'\"")) from None
    except ValueError as error:
        raise HTTPException(status.HTTP_409_CONFLICT, str(error)) from None
    session.commit()
    return episode


@router.post("/{episode_id}/trash", response_model=EpisodeOut)
def trash_episode(episode_id: DbId, body: TrashIn, session: SessionDep, user: ResearcherUser):
    """Out of the labeling queue and of new datasets (datasets built already keep it); kept on
    disk until `vbt trash empty`."""
    return _moved(session, lambda: trash.trash(session, episode_id, user, body.reason))


@router.post("/{episode_id}/restore", response_model=EpisodeOut)
def restore_episode(episode_id: DbId, session: SessionDep, user: ResearcherUser):
    return _moved(session, lambda: trash.restore(session, episode_id, user))
