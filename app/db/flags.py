"""An episode's quality flags in the store: computed from its stored steps and frames when it
is saved (app/db/recorder.py), decided by its labelers (app/db/votes.py) or predicted by a new
success model (app/services/success.py), and by `vbt flags backfill` for episodes stored
before flags were (those with no `flagged_at`).

A recomputation keeps each flag that is raised again as it was (a dismissed one stays
dismissed) and removes those no longer raised. A/B rollouts (protocol `evaluation`) are not
flagged: they are a policy's, not data a person collected, and would fill the review queue."""

from __future__ import annotations

import logging

from sqlalchemy import delete, func, select, update
from sqlalchemy.orm import Session, selectinload, sessionmaker

from app.db import audit
from app.db.models import Episode, EpisodeFlag, User, utcnow
from app.db.stored_steps import first_ee, past_steps
from app.db.success_models import predictions
from app.db.votes import majority_labels
from vbt_core.data.flags import Trace, quality_flags
from vbt_core.protocols import COLLECTION_PROTOCOLS

log = logging.getLogger(__name__)


def trace_of(session: Session, episode: Episode) -> Trace:
    majority = majority_labels(session, [episode.id]).get(episode.id)
    return Trace.from_steps(episode.protocol, first_ee(session, episode.id), past_steps(session, episode.id),
                            episode.success, episode.operator_success, majority,
                            predictions(session, [episode.id]).get(episode.id))


def flag_episode(session: Session, episode_id: int) -> list[EpisodeFlag]:
    """Compute the episode's flags now and store them; returns them in step order."""
    episode = session.get(Episode, episode_id)
    if episode is None or episode.status != "complete":
        return []
    found = quality_flags(trace_of(session, episode)) if episode.protocol in COLLECTION_PROTOCOLS else []
    kept = {(f.name, f.start_step, f.end_step): f for f in session.scalars(
        select(EpisodeFlag).where(EpisodeFlag.episode_id == episode_id))}
    wanted = {(f.name, f.start, f.end): f for f in found}
    gone = [row.id for key, row in kept.items() if key not in wanted]
    if gone:
        session.execute(delete(EpisodeFlag).where(EpisodeFlag.id.in_(gone)))
    for key, flag in wanted.items():
        if key in kept:
            kept[key].reason = flag.reason[:255]
        else:
            session.add(EpisodeFlag(episode_id=episode_id, name=flag.name, start_step=flag.start,
                                    end_step=flag.end, reason=flag.reason[:255]))
    session.execute(update(Episode).where(Episode.id == episode_id).values(flagged_at=utcnow()))
    session.flush()
    return list(session.scalars(select(EpisodeFlag).where(EpisodeFlag.episode_id == episode_id)
                                .order_by(EpisodeFlag.start_step, EpisodeFlag.id)))


def dismiss(session: Session, episode_id: int, by: User | None, note: str = "") -> list[str]:
    """A reviewer keeps the episode: its open flags dismissed, audited. Returns their names;
    LookupError if the episode has none open."""
    names = list(session.scalars(update(EpisodeFlag).where(EpisodeFlag.episode_id == episode_id,
                                                           EpisodeFlag.dismissed_at.is_(None))
                                 .values(dismissed_at=utcnow(), dismissed_by=None if by is None else by.id)
                                 .returning(EpisodeFlag.name)))
    if not names:
        raise LookupError(f"episode {episode_id}: no open flags")
    audit.record(session, by, "flags_dismissed", f"episode {episode_id}", flags=sorted(names), note=note)
    return names


def review_queue(session: Session, limit: int, offset: int = 0) -> tuple[int, list[Episode]]:
    """Episodes out of the trash with open flags, worst first: the most open flags, then the
    longest flagged stretch, then the oldest. (total, the page)."""
    open_flags = (select(EpisodeFlag.episode_id, func.count().label("flags"),
                         func.max(EpisodeFlag.end_step - EpisodeFlag.start_step).label("longest"))
                  .where(EpisodeFlag.dismissed_at.is_(None)).group_by(EpisodeFlag.episode_id).subquery())
    base = (select(Episode).join(open_flags, open_flags.c.episode_id == Episode.id)
            .where(Episode.trashed_at.is_(None)))
    total = session.scalar(select(func.count()).select_from(base.subquery()))
    page = session.scalars(base.options(selectinload(Episode.flags), selectinload(Episode.key_events))
                           .order_by(open_flags.c.flags.desc(), open_flags.c.longest.desc(), Episode.id)
                           .limit(limit).offset(offset))
    return total, list(page)


def flag_saved(sessions: sessionmaker[Session], episode_id: int) -> None:
    """Flags for an episode just saved, in a transaction of their own: a failure here never
    loses the episode (it stays unflagged, and `vbt flags backfill` picks it up)."""
    try:
        with sessions.begin() as session:
            flag_episode(session, episode_id)
    except Exception:  # noqa: BLE001 - logged; the episode is safe and the backfill retries it
        log.exception("flags: episode %s saved but not flagged", episode_id)


def backfill(sessions: sessionmaker[Session], everything: bool = False, on_episode=lambda done, total: None) -> int:
    """Flag every complete episode not flagged yet (`everything`: all of them again), one
    transaction each, so an interrupted backfill resumes where it stopped. Returns how many."""
    with sessions() as session:
        query = select(Episode.id).where(Episode.status == "complete")
        if not everything:
            query = query.where(Episode.flagged_at.is_(None))
        ids = list(session.scalars(query.order_by(Episode.id)))
    for i, episode_id in enumerate(ids):
        with sessions.begin() as session:
            flag_episode(session, episode_id)
        on_episode(i + 1, len(ids))
    return len(ids)
