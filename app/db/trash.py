"""The trash: researchers and admins move an episode there (with a reason) and back. A trashed
episode leaves the labeling queue (its votes are kept) and is never drawn into a new dataset;
datasets built before keep it, since they are versioned. Only `empty` deletes, and never an
episode a dataset or an A/B evaluation holds. Every move is audited. Callers commit."""

from __future__ import annotations

from sqlalchemy import delete, exists, select, update
from sqlalchemy.orm import Session

from app.db import audit
from app.db.models import DatasetEpisode, Episode, EvaluationEpisode, User, utcnow

REASON_MAX = 255


def _episode(session: Session, episode_id: int) -> Episode:
    episode = session.get(Episode, episode_id)
    if episode is None:
        raise LookupError(f"episode {episode_id}: not found")
    return episode


def trash(session: Session, episode_id: int, by: User | None, reason: str) -> Episode:
    """Move the episode to the trash; ValueError if it is there already or still recording."""
    reason = (reason or "").strip()
    if not 1 <= len(reason) <= REASON_MAX:
        raise ValueError(f"reason: say why, in 1..{REASON_MAX} characters")
    episode = _episode(session, episode_id)
    if episode.status == "recording":
        raise ValueError(f"episode {episode_id}: still recording; discard it in the cockpit, or trash it once ended")
    moved = session.execute(update(Episode).where(Episode.id == episode_id, Episode.trashed_at.is_(None))
                            .values(trashed_at=utcnow(), trash_reason=reason)).rowcount
    if not moved:
        raise ValueError(f"episode {episode_id}: in the trash already")
    audit.record(session, by, "episode_trashed", f"episode {episode_id}", reason=reason)
    session.refresh(episode)
    return episode


def restore(session: Session, episode_id: int, by: User | None) -> Episode:
    """Bring the episode back from the trash; ValueError if it is not there."""
    episode = _episode(session, episode_id)
    moved = session.execute(update(Episode).where(Episode.id == episode_id, Episode.trashed_at.is_not(None))
                            .values(trashed_at=None, trash_reason=None)).rowcount
    if not moved:
        raise ValueError(f"episode {episode_id}: not in the trash")
    audit.record(session, by, "episode_restored", f"episode {episode_id}")
    session.refresh(episode)
    return episode


def empty(session: Session, by: User | None) -> tuple[list[int], list[int]]:
    """Delete the trashed episodes (steps, frames, votes with them) that no dataset or A/B
    evaluation holds; returns (deleted ids, kept ids)."""
    held = (exists().where(DatasetEpisode.episode_id == Episode.id)
            | exists().where(EvaluationEpisode.episode_id == Episode.id))
    trashed = Episode.trashed_at.is_not(None)
    # The conditions go with the DELETE itself: an episode restored meanwhile is not deleted.
    deleted = sorted(session.scalars(delete(Episode).where(trashed, ~held).returning(Episode.id)))
    kept = list(session.scalars(select(Episode.id).where(trashed, held).order_by(Episode.id)))
    if deleted:
        audit.record(session, by, "trash_emptied", f"{len(deleted)} episode(s)", episodes=deleted, kept=kept)
    return deleted, kept
