"""Episodes: lists (filtered, paginated), one episode's steps and frames for the episode
browser, and the trash. Researchers and admins see every episode, operators their own,
labelers none (they are blinded)."""

from dataclasses import replace
from typing import Literal

from fastapi import APIRouter, HTTPException, Path, Query, Response, status

from app.api.deps import DATASET_NAME, MAX_ID, READERS, USER_NAME, CurrentUser, DbId, PageDep, ResearcherUser, SessionDep
from app.api.schemas import EpisodeDetail, EpisodeLabel, EpisodeOut, EpisodeStatus, TrashIn
from app.db import trash, votes
from app.db.models import CAMERAS, PROTOCOLS, Episode
from vbt_core.data.flags import FLAG_NAMES
from vbt_core.protocols.events import KINDS as EVENT_KINDS
from app.db.queries import (EpisodeFilter, count_episodes, episode_steps, frame_png, get_dataset, get_user,
                            list_episodes)

router = APIRouter(prefix="/episodes", tags=["episodes"])
VOTE_FLAGS = ("label_vs_sim", "model_vs_label")  # they read the labelers' majority: for researchers and admins


def _out(user, episode: Episode) -> EpisodeOut:
    out = EpisodeOut.model_validate(episode)
    if user.role not in READERS:
        out.flags = [f for f in out.flags if f.name not in VOTE_FLAGS]
    return out


def _visible(user, episode: Episode) -> bool:
    """Researchers and admins see every episode; operators their own; labelers none (blinded)."""
    return user.role in READERS or (user.role == "operator" and episode.operator_id == user.id)


@router.get("", response_model=list[EpisodeOut])
def episodes(session: SessionDep, user: CurrentUser, response: Response,
             protocol: Literal[*PROTOCOLS] | None = Query(None),
             status_: EpisodeStatus | None = Query(None, alias="status"),
             trashed: bool = Query(False, description="list the trash instead"),
             operator: str | None = Query(None, pattern=USER_NAME, max_length=64, description="recorded by this user"),
             key_event: Literal[*EVENT_KINDS] | None = Query(None, description="holding a key event of this kind"),
             dataset: str | None = Query(None, pattern=DATASET_NAME, max_length=128,
                                         description="in this dataset (its latest version)"),
             success: bool | None = Query(None, description="the simulator's verdict"),
             label: Literal["success", "failure", "undecided"] | None = Query(None, description="the labelers' majority"),
             flag: Literal[*FLAG_NAMES] | None = Query(None, description="raising this quality flag, not dismissed"),
             newest_first: bool = Query(False, description="the newest episodes first (default: the oldest)"),
             page: PageDep = None):
    """A page of episodes (oldest first unless newest_first); the header X-Total-Count says how many match.
    Operators see their own only; labelers none (they are blinded)."""
    if user.role == "labeler":
        raise HTTPException(status.HTTP_403_FORBIDDEN, "labelers see episodes only through the labeling queue")
    where = EpisodeFilter(protocol, [status_] if status_ else None, trashed, key_event=key_event, success=success,
                          label=label, flag=flag)
    if user.role not in READERS:
        if label is not None or dataset is not None or flag in VOTE_FLAGS:
            raise HTTPException(status.HTTP_403_FORBIDDEN, "label, dataset, flag=label_vs_sim or model_vs_label: filters "
                                                           "for researchers and admins (votes and datasets are "
                                                           "theirs to see)")
        where = replace(where, operator_id=user.id)
    if operator is not None:
        found = get_user(session, operator)
        if found is None or (where.operator_id is not None and found.id != where.operator_id):
            response.headers["X-Total-Count"] = "0"
            return []
        where = replace(where, operator_id=found.id)
    if dataset is not None:
        try:
            where = replace(where, dataset_id=get_dataset(session, dataset).id)
        except LookupError as error:
            raise HTTPException(status.HTTP_404_NOT_FOUND, str(error).strip("'\"")) from None
    response.headers["X-Total-Count"] = str(count_episodes(session, where))
    return [_out(user, e) for e in list_episodes(session, where=where, limit=page.limit, offset=page.offset,
                                                 newest_first=newest_first)]


def _visible_episode(session, user, episode_id: int) -> Episode:
    found = session.get(Episode, episode_id)
    if found is None or not _visible(user, found):
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"episode {episode_id}: not found")
    return found


@router.get("/{episode_id}", response_model=EpisodeOut)
def episode(episode_id: DbId, session: SessionDep, user: CurrentUser):
    return _out(user, _visible_episode(session, user, episode_id))


@router.get("/{episode_id}/steps", response_model=EpisodeDetail)
def episode_detail(episode_id: DbId, session: SessionDep, user: CurrentUser) -> EpisodeDetail:
    """Every step, for the episode browser; the votes and label for researchers and admins."""
    found = _visible_episode(session, user, episode_id)
    label = votes.episode_label(session, episode_id) if user.role in READERS else None
    return EpisodeDetail(episode=_out(user, found), steps=episode_steps(session, episode_id),
                         label=None if label is None else EpisodeLabel.model_validate(label))


@router.get("/{episode_id}/frames/{index}/{camera}", response_class=Response,
            responses={200: {"content": {"image/png": {}}}})
def frame(episode_id: DbId, session: SessionDep, user: CurrentUser, index: int = Path(ge=0, le=MAX_ID),
          camera: Literal[*CAMERAS] = Path()) -> Response:
    """Observation `index` (0: the first) of either camera, as stored."""
    _visible_episode(session, user, episode_id)
    png = frame_png(session, episode_id, index, camera)
    if png is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"episode {episode_id}: no frame {index}")
    return Response(png, media_type="image/png", headers={"Cache-Control": "private, max-age=3600"})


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
