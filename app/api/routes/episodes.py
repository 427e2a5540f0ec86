from typing import Literal

from fastapi import APIRouter, HTTPException, Query, status

from app.api.deps import CurrentUser, DbId, SessionDep
from app.api.schemas import EpisodeOut, EpisodeStatus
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
             status_: EpisodeStatus | None = Query(None, alias="status")):
    if user.role == "labeler":
        raise HTTPException(status.HTTP_403_FORBIDDEN, "labelers see episodes only through the labeling queue")
    found = list_episodes(session, protocol, [status_] if status_ else None)
    return [e for e in found if _visible(user, e)]


@router.get("/{episode_id}", response_model=EpisodeOut)
def episode(episode_id: DbId, session: SessionDep, user: CurrentUser):
    found = session.get(Episode, episode_id)
    if found is None or not _visible(user, found):
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"episode {episode_id}: not found")
    return found
