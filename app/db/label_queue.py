"""The labeling queue: which episodes wait for votes, which one a labeler gets next, and the
frames a labeler is shown.

Complete episodes join the queue with a random key; frame URLs name that key, never the
episode, so they say nothing about it (not even its length). Callers commit.
"""

from __future__ import annotations

import secrets
from collections.abc import Sequence

from sqlalchemy import Select, exists, func, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from app.db.models import CAMERAS, VOTES_PER_EPISODE, Episode, LabelRequest, User, Vote
from app.db.queries import frame_png

QUEUED_STATUSES = ("complete",)
RECENT_FRAMES = 4  # frames before the final one that a labeler may ask to see


def enqueue(session: Session, episode_ids: Sequence[int] | None = None, kind: str = "collection") -> int:
    """Queue the complete episodes (all, or those of `episode_ids`) not queued yet; returns
    how many. Keys are random so that labelers' image URLs say nothing about the episode."""
    query = select(Episode.id).where(Episode.status.in_(QUEUED_STATUSES),
                                     ~exists().where(LabelRequest.episode_id == Episode.id))
    if episode_ids is not None:
        query = query.where(Episode.id.in_(list(episode_ids)))
    missing = list(session.scalars(query))
    session.add_all(LabelRequest(episode_id=i, key=secrets.token_urlsafe(18), kind=kind) for i in missing)
    session.flush()
    return len(missing)


def refresh_queue(session: Session) -> None:
    """enqueue() in a transaction of its own, so episodes join the queue however they were
    recorded (CLI, cockpit). A concurrent refresh that queued them first simply wins."""
    try:
        if enqueue(session):
            session.commit()
    except IntegrityError:
        pass
    finally:
        session.rollback()


def _open_to(user: User) -> Select:
    """Requests `user` may still vote on: under three votes, not theirs, not voted by them."""
    return (select(LabelRequest).join(Episode, Episode.id == LabelRequest.episode_id)
            .where(LabelRequest.num_votes < VOTES_PER_EPISODE, Episode.operator_id != user.id,
                   ~exists().where(Vote.episode_id == LabelRequest.episode_id, Vote.labeler_id == user.id)))


def next_request(session: Session, user: User, skip: Sequence[int] = ()) -> LabelRequest | None:
    """A random request open to `user`, leaving out the episodes in `skip`."""
    query = _open_to(user).where(LabelRequest.episode_id.not_in(list(skip)))
    return session.scalar(query.order_by(func.random()).limit(1))


def open_count(session: Session, user: User) -> int:
    return session.scalar(select(func.count()).select_from(_open_to(user).subquery()))


def recent_count(session: Session, request: LabelRequest) -> int:
    return min(RECENT_FRAMES, session.get(Episode, request.episode_id).num_steps)


def queued_frame_png(session: Session, key: str, camera: str, back: int, viewer: User | None) -> bytes | None:
    """The PNG of `camera`, `back` frames before the final one (0: the final frame) of the
    episode queued under `key`; None for a bad key, or when `viewer` recorded the episode
    (viewer None: someone who may see every episode)."""
    request = session.scalar(select(LabelRequest).where(LabelRequest.key == key))
    if request is None or camera not in CAMERAS or not 0 <= back <= RECENT_FRAMES:
        return None
    episode = session.get(Episode, request.episode_id)
    if viewer is not None and episode.operator_id == viewer.id:
        return None
    return frame_png(session, episode.id, episode.num_steps - back, camera)
