"""The labeling queue: which episodes wait for votes, which one a labeler gets next, and the
frames a labeler is shown.

Complete episodes join the queue with a random key. A labeler knows an item by that key only
(never the episode's id, which tells collection order and with it blocks of one protocol or
one A/B job), and only once the queue has served it to them (a lease): frames and votes of any
other key are refused. Every frame they see goes through one decode, resize and encode path
to one size, stored uncompressed (so every frame's PNG has the same length: no byte of it
tells the size or encoder it was recorded with), and there are always RECENT_FRAMES frames
before the final one (a short episode's first frame repeats), so neither the bytes nor the
count tells how an episode was made. With a success model, items it is least sure of come
first, in coarse bands that say nothing of which way it leans (app/db/success_models.py).
Callers commit.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence

import cv2
import numpy as np
from sqlalchemy import Select, exists, func, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from app.db.models import CAMERAS, VOTES_PER_EPISODE, Episode, LabelLease, LabelRequest, User, Vote
from app.db.queries import frame_png
from app.db.success_models import certainty_band, predictions

QUEUED_STATUSES = ("complete",)
RECENT_FRAMES = 4  # frames before the final one that a labeler may ask to see
# Keys a labeler may pass over in one sitting. Each labeler meets the queue in an order of
# their own, fixed per item (`_rank`), and can look past only this many of its items: someone
# handed a key cannot skip their way to it in a queue of any size, so colluders cannot pile
# onto one item.
MAX_SKIPS = 50


def enqueue(session: Session, episode_ids: Sequence[int] | None = None, kind: str = "collection") -> int:
    """Queue the complete episodes (all, or those of `episode_ids`) not queued yet; returns
    how many. Keys are random so that labelers' image URLs say nothing about the episode."""
    query = select(Episode.id).where(Episode.status.in_(QUEUED_STATUSES),
                                     ~exists().where(LabelRequest.episode_id == Episode.id))
    if episode_ids is not None:
        query = query.where(Episode.id.in_(list(episode_ids)))
    missing = list(session.scalars(query))
    session.add_all(LabelRequest(episode_id=i, kind=kind) for i in missing)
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


def _rank(user: User, key: str) -> bytes:
    """Where the item `key` stands in `user`'s order: the same each time they ask, unrelated
    to anyone else's order, and unknown until the item is served (keys are secret)."""
    return hashlib.blake2b(f"{user.id}:{key}".encode(), digest_size=8).digest()


def next_request(session: Session, user: User, skip: Sequence[str] = (),
                 uncertainty_first: bool = False) -> LabelRequest | None:
    """The first request in `user`'s order that is open to them, leaving out the keys in
    `skip` (at most MAX_SKIPS), leased to them. With `uncertainty_first`, the order is the
    newest success model's certainty band first (least sure first), then `user`'s own."""
    if len(skip) > MAX_SKIPS:
        raise ValueError(f"skip: at most {MAX_SKIPS} keys")
    open_items = session.execute(_open_to(user).where(LabelRequest.key.not_in(list(skip)))
                                 .with_only_columns(LabelRequest.id, LabelRequest.key, LabelRequest.episode_id)).all()
    if not open_items:
        return None
    predicted = predictions(session, [item.episode_id for item in open_items]) if uncertainty_first else {}
    first = min(open_items, key=lambda item: (certainty_band(predicted.get(item.episode_id)), _rank(user, item.key)))
    request = session.get(LabelRequest, first.id)
    if leased(session, request.key, user) is None:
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
    """The PNG at `size` x `size`: decoded, resized (OpenCV's area interpolation, even when it
    is already that size) and encoded at zlib level 0, whose length depends on the size alone
    (measured: 27,848 bytes at 96 x 96 for frames recorded at 32, 96 and 128)."""
    image = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    resized = cv2.resize(image, (size, size), interpolation=cv2.INTER_AREA)
    ok, encoded = cv2.imencode(".png", resized, [cv2.IMWRITE_PNG_COMPRESSION, 0])
    if not ok:
        raise ValueError(f"frame: OpenCV could not encode a {size} x {size} PNG")
    return encoded.tobytes()
