"""Voting: casting and changing votes, the one majority rule, an episode's label, and an
admin's reopen.

The rules hold on the server, never only in the page. The schema (app.db.models) keeps the
counting ones even against hand-written SQL: one vote per labeler per episode, at most three
(slots 1..3). This module adds the rest: no vote on one's own episode, changes only before the
third vote, each cast, change and withdrawal appended to `vote_events`. Every write first takes
the episode's `label_requests` row with a guarded UPDATE, which serialises concurrent voters on
SQLite and PostgreSQL alike. Callers commit.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from sqlalchemy import Select, case, delete, func, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from app.db import audit
from app.db.models import (VOTES_PER_EPISODE, Dataset, DatasetEpisode, Episode, LabelLease, LabelRequest, User,
                           Vote, VoteEvent, new_label_key, utcnow)


class Refused(Exception):
    """A labeling action the rules forbid. `reason`: "missing" (no such episode or vote),
    "own" (the labeler recorded the episode) or "conflict" (voted already, decided, in use)."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class Label:
    episode_id: int
    votes: int
    success_votes: int
    round: int

    @property
    def decided(self) -> bool:
        return self.votes == VOTES_PER_EPISODE

    @property
    def success(self) -> bool | None:
        return _decide(self.success_votes, self.votes)


def _decide(success_votes: int, votes: int) -> bool | None:
    """The one majority rule: three votes decide, and two or three for success make a success."""
    return 2 * success_votes > votes if votes == VOTES_PER_EPISODE else None


def majority(votes: Sequence[bool]) -> bool | None:
    """The label these votes give; None before the third."""
    return _decide(sum(votes), len(votes))


def tally(session: Session, user: User) -> dict[str, int]:
    """`user`'s own standing votes: how many, and how many say success."""
    votes, yes = session.execute(select(func.count(), func.sum(case((Vote.success, 1), else_=0)))
                                 .where(Vote.labeler_id == user.id)).one()
    return {"votes": votes, "success": yes or 0, "failure": votes - (yes or 0)}


def _request_for(session: Session, episode_id: int, user: User) -> LabelRequest:
    episode = session.get(Episode, episode_id)
    if episode is None:
        raise Refused("missing", f"episode {episode_id}: not found")
    if episode.operator_id == user.id:
        raise Refused("own", f"episode {episode_id}: you recorded it, and no one votes on their own episodes")
    request = session.scalar(select(LabelRequest).where(LabelRequest.episode_id == episode_id))
    if request is None:
        raise Refused("missing", f"episode {episode_id}: not in the labeling queue (only complete episodes are)")
    return request


def _lock(session: Session, request: LabelRequest, **values) -> tuple[int, int] | None:
    """Take the request's row if it is still open, applying `values`; (num_votes, round)
    after the update, or None when it already has its three votes."""
    return session.execute(
        update(LabelRequest)
        .where(LabelRequest.id == request.id, LabelRequest.num_votes < VOTES_PER_EPISODE)
        .values(updated_at=utcnow(), **values)
        .returning(LabelRequest.num_votes, LabelRequest.round)
        .execution_options(synchronize_session=False)).one_or_none()


def _own_vote(session: Session, episode_id: int, user: User) -> Vote | None:
    return session.scalar(select(Vote).where(Vote.episode_id == episode_id, Vote.labeler_id == user.id))


def cast_vote(session: Session, episode_id: int, user: User, success: bool) -> Vote:
    """`user`'s vote on episode `episode_id`, in the next free slot."""
    request = _request_for(session, episode_id, user)
    locked = _lock(session, request, num_votes=LabelRequest.num_votes + 1)
    if _own_vote(session, episode_id, user) is not None:
        raise Refused("conflict", f"episode {episode_id}: you have voted on it already; PUT to change your vote")
    if locked is None:
        raise Refused("conflict", f"episode {episode_id}: already has its {VOTES_PER_EPISODE} votes")
    slot, round_ = locked
    if slot == VOTES_PER_EPISODE:
        session.execute(update(LabelRequest).where(LabelRequest.id == request.id).values(decided_at=utcnow())
                        .execution_options(synchronize_session=False))
    vote = Vote(episode_id=episode_id, labeler_id=user.id, slot=slot, success=success)
    session.add_all([vote, VoteEvent(episode_id=episode_id, labeler_id=user.id, actor_id=user.id,
                                     action="cast", success=success, round=round_)])
    try:
        session.flush()
    except IntegrityError:  # the schema's backstop; the lock above should leave nothing to catch
        raise Refused("conflict", f"episode {episode_id}: this vote would break the one-vote or "
                                  f"{VOTES_PER_EPISODE}-vote rule") from None
    return vote


def change_vote(session: Session, episode_id: int, user: User, success: bool) -> Vote:
    """Change `user`'s vote, allowed only while the episode is undecided."""
    request = _request_for(session, episode_id, user)
    locked = _lock(session, request)
    vote = _own_vote(session, episode_id, user)
    if vote is None:
        raise Refused("missing", f"episode {episode_id}: you have no vote on it; POST one first")
    if vote.success == success:
        return vote  # the same answer decided or not: a repeat must not tell which
    if locked is None:
        raise Refused("conflict", f"episode {episode_id}: decided; its votes can no longer change")
    vote.success, vote.updated_at = success, utcnow()
    session.add(VoteEvent(episode_id=episode_id, labeler_id=user.id, actor_id=user.id,
                          action="changed", success=success, round=locked[1]))
    session.flush()
    return vote


def reopen(session: Session, episode_id: int, admin: User, reason: str) -> Label:
    """Withdraw the episode's votes (kept in the audit trail) and queue it for three new ones,
    under a new key with no leases: a new round that its earlier voters cannot tell from any
    other item. Refused while a majority-labelled dataset holds the episode: its rewards must
    not change."""
    request = session.scalar(select(LabelRequest).where(LabelRequest.episode_id == episode_id))
    if request is None:
        raise Refused("missing", f"episode {episode_id}: not in the labeling queue")
    round_ = session.execute(
        update(LabelRequest).where(LabelRequest.id == request.id)
        .values(num_votes=0, round=LabelRequest.round + 1, decided_at=None, updated_at=utcnow(), key=new_label_key())
        .returning(LabelRequest.round).execution_options(synchronize_session=False)).scalar_one()
    users = session.execute(
        select(Dataset.name, Dataset.version).join(DatasetEpisode, DatasetEpisode.dataset_id == Dataset.id)
        .where(DatasetEpisode.episode_id == episode_id, Dataset.label_source == "majority")).all()
    if users:
        names = ", ".join(f"{name} v{version}" for name, version in users)
        raise Refused("conflict", f"episode {episode_id}: its majority label is used by dataset(s) {names}")
    votes = session.scalars(select(Vote).where(Vote.episode_id == episode_id)).all()
    session.add_all(VoteEvent(episode_id=episode_id, labeler_id=v.labeler_id, actor_id=admin.id, action="withdrawn",
                              success=v.success, round=round_ - 1, reason=reason) for v in votes)
    session.execute(delete(Vote).where(Vote.episode_id == episode_id))
    session.execute(delete(LabelLease).where(LabelLease.request_id == request.id))
    audit.record(session, admin, "label_reopened", f"episode {episode_id}", reason=reason, round=round_)
    return Label(episode_id, 0, 0, round_)


def episode_label(session: Session, episode_id: int) -> Label | None:
    """The episode's votes so far; None if there is no such episode."""
    if session.get(Episode, episode_id) is None:
        return None
    votes, yes = session.execute(select(func.count(), func.sum(case((Vote.success, 1), else_=0)))
                                 .where(Vote.episode_id == episode_id)).one()
    round_ = session.scalar(select(LabelRequest.round).where(LabelRequest.episode_id == episode_id))
    return Label(episode_id, votes, yes or 0, round_ or 0)


def decided_episodes(success: bool | None = None) -> Select:
    """(episode id, success votes) of the episodes three votes decide, of those decided
    `success` when given: _decide's rule in SQL, for queries that filter by label."""
    yes = func.sum(case((Vote.success, 1), else_=0))
    query = select(Vote.episode_id, yes).group_by(Vote.episode_id).having(func.count() == VOTES_PER_EPISODE)
    if success is None:
        return query
    return query.having(yes * 2 > VOTES_PER_EPISODE if success else yes * 2 <= VOTES_PER_EPISODE)


def majority_labels(session: Session, episode_ids: Sequence[int]) -> dict[int, bool]:
    """{episode id: majority} for the decided episodes among `episode_ids` (a label source)."""
    rows = session.execute(decided_episodes().where(Vote.episode_id.in_(list(episode_ids))))
    return {episode_id: _decide(count, VOTES_PER_EPISODE) for episode_id, count in rows}
