"""The review queue: flagged episodes worst first, for researchers and admins to keep (the
flags dismissed, audited) or trash (POST /api/episodes/{id}/trash, audited)."""

from fastapi import APIRouter, HTTPException, Response, status

from app.api.deps import DbId, PageDep, ResearcherUser, SessionDep
from app.api.schemas import DismissIn, EpisodeOut
from app.db import flags
from app.db.models import Episode

router = APIRouter(tags=["review"])


@router.get("/review", response_model=list[EpisodeOut])
def review(session: SessionDep, _: ResearcherUser, page: PageDep, response: Response):
    """Episodes out of the trash with open flags: the most flags first, then the longest
    flagged stretch. X-Total-Count: how many wait."""
    total, episodes = flags.review_queue(session, page.limit, page.offset)
    response.headers["X-Total-Count"] = str(total)
    return episodes


@router.post("/episodes/{episode_id}/flags/dismiss", response_model=EpisodeOut)
def dismiss(episode_id: DbId, body: DismissIn, session: SessionDep, user: ResearcherUser):
    """Keep the episode: its open flags are dismissed (a recomputation leaves them so), audited."""
    try:
        flags.dismiss(session, episode_id, user, body.note)
    except LookupError as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error).strip("'\"")) from None
    session.commit()
    episode = session.get(Episode, episode_id)
    session.refresh(episode)
    return episode
