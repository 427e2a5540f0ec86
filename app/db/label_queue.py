"""The labeling queue: which episodes wait for votes, which one a labeler gets next, and the
frames a labeler is shown.

Complete episodes join the queue with a random key. A labeler knows an item by that key only
(never the episode's id, which tells collection order and with it blocks of one protocol or
one A/B job), and only once the queue has served it to them (a lease): frames and votes of any
other key are refused. Every frame they see is resampled to one size, and there are always
RECENT_FRAMES frames before the final one (a short episode's first frame repeats), so neither
the size nor the count tells how an episode was made. Callers commit.
"""

from __future__ import annotations

import io
import secrets
from collections.abc import Sequence

from PIL import Image
from sqlalchemy import Select, exists, func, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from app.db.models import CAMERAS, VOTES_PER_EPISODE, Episode, LabelLease, LabelRequest, User, Vote
from app.db.queries import frame_png
from vbt_core.data.codec import PNG_COMPRESS_LEVEL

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
    """Requests `user` may still vote on: under three votes, not theirs, not voted by them,
    not in the trash."""
    return (select(LabelRequest).join(Episode, Episode.id == LabelRequest.episode_id)
            .where(LabelRequest.num_votes < VOTES_PER_EPISODE, Episode.operator_id != user.id,
                   Episode.trashed_at.is_(None),
                   ~exists().where(Vote.episode_id == LabelRequest.episode_id, Vote.labeler_id == user.id)))


def next_request(session: Session, user: User, skip: Sequence[str] = ()) -> LabelRequest | None:
    """A random request open to `user`, leaving out the keys in `skip`, leased to them."""
    query = _open_to(user).where(LabelRequest.key.not_in(list(skip)))
    request = session.scalar(query.order_by(func.random()).limit(1))
    if request is not None and leased(session, request.key, user) is None:
        try:
            with session.begin_nested():  # the same labeler's two tabs may race to lease one item
                session.add(LabelLease(request_id=request.id, labeler_id=user.id))
        except IntegrityError:
            pass
    return request


def leased(session: Session, key: str, user: User) -> LabelRequest | None:
    """The request queued under `key` if the queue served it to `user` (and it is not in the
    trash since); else None."""
    return session.scalar(select(LabelRequest).join(LabelLease, LabelLease.request_id == LabelRequest.id)
                          .join(Episode, Episode.id == LabelRequest.episode_id)
                          .where(LabelRequest.key == key, LabelLease.labeler_id == user.id, Episode.trashed_at.is_(None)))


def open_count(session: Session, user: User) -> int:
    return session.scalar(select(func.count()).select_from(_open_to(user).subquery()))


def queued_frame_png(session: Session, key: str, camera: str, back: int, size: int, viewer: User | None) -> bytes | None:
    """The PNG of `camera`, `back` frames before the final one (0: the final frame; past the
    first frame, the first frame again) of the episode queued under `key`, resampled to
    `size` x `size`; None for a bad key or one never served to `viewer` (None: someone who may
    see every episode)."""
    if camera not in CAMERAS or not 0 <= back <= RECENT_FRAMES:
        return None
    request = (session.scalar(select(LabelRequest).where(LabelRequest.key == key)) if viewer is None
               else leased(session, key, viewer))
    if request is None:
        return None
    episode = session.get(Episode, request.episode_id)
    png = frame_png(session, episode.id, max(episode.num_steps - back, 0), camera)
    return None if png is None else resampled_png(png, size)


def resampled_png(png: bytes, size: int) -> bytes:
    """The PNG at `size` x `size` (Pillow's antialiased bicubic; unchanged if already that size)."""
    with Image.open(io.BytesIO(png), formats=("PNG",)) as image:
        if image.size == (size, size):
            return png
        buffer = io.BytesIO()
        image.convert("RGB").resize((size, size), Image.Resampling.BICUBIC).save(
            buffer, format="PNG", compress_level=PNG_COMPRESS_LEVEL)
        return buffer.getvalue()
