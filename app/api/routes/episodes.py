from fastapi import APIRouter, HTTPException, Query, status

from app.api.deps import CurrentUser, SessionDep
from app.api.schemas import EpisodeOut
from app.db.models import EPISODE_STATUSES, PROTOCOLS, Episode
from app.db.queries import list_episodes

router = APIRouter(prefix="/episodes", tags=["episodes"])
READERS = ("researcher", "admin")


def _visible(user, episode: Episode) -> bool:
    """Researchers and admins see every episode; operators their own; labelers none (blinded)."""
    return user.role in READERS or (user.role == "operator" and episode.operator_id == user.id)


@router.get("", response_model=list[EpisodeOut])
def episodes(session: SessionDep, user: CurrentUser,
             protocol: str | None = Query(None, description=f"one of {', '.join(PROTOCOLS)}"),
             status_: str | None = Query(None, alias="status", description=f"one of {', '.join(EPISODE_STATUSES)}")):
    if user.role == "labeler":
        raise HTTPException(status.HTTP_403_FORBIDDEN, "labelers see episodes only through the labeling queue")
    if protocol is not None and protocol not in PROTOCOLS:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_ENTITY, f"protocol: expected one of {', '.join(PROTOCOLS)}")
    if status_ is not None and status_ not in EPISODE_STATUSES:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_ENTITY,
                            f"status: expected one of {', '.join(EPISODE_STATUSES)}")
    found = list_episodes(session, protocol, [status_] if status_ else None)
    return [e for e in found if _visible(user, e)]


@router.get("/{episode_id}", response_model=EpisodeOut)
def episode(episode_id: int, session: SessionDep, user: CurrentUser):
    found = session.get(Episode, episode_id)
    if found is None or not _visible(user, found):
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"episode {episode_id}: not found")
    return found
