"""Labeling: the queue of episodes waiting for votes, the voting rules, majority labels and
the quality figures over them.

The rules hold on the server, never only in the page. The schema (app.db.models) keeps the
counting ones even against hand-written SQL: one vote per labeler per episode, at most three
(slots 1..3). This module adds the rest: no vote on one's own episode, changes only before the
third vote, each cast, change and withdrawal appended to `vote_events`. Every write first takes
the episode's `label_requests` row with a guarded UPDATE, which serialises concurrent voters on
SQLite and PostgreSQL alike. Callers commit.
"""

from __future__ import annotations

import secrets
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass

from sqlalchemy import Select, case, delete, exists, func, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from app.db.models import (VOTES_PER_EPISODE, Dataset, DatasetEpisode, Episode, LabelRequest, User, Vote,
                           VoteEvent, utcnow)
from app.db.queries import frame_png

QUEUED_STATUSES = ("complete",)
CAMERAS = ("wrist", "overhead")
RECENT_FRAMES = 4  # frames before the final one that a labeler may ask to see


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


def fleiss_kappa(success_counts: Sequence[int], raters: int = VOTES_PER_EPISODE) -> float | None:
    """Fleiss' kappa for two categories, from each subject's number of success votes out of
    `raters`. None when it is undefined: no subjects, or every vote in one category."""
    if not success_counts:
        return None
    n, subjects = raters, len(success_counts)
    p_success = sum(success_counts) / (subjects * n)
    expected = p_success ** 2 + (1 - p_success) ** 2
    if expected >= 1:
        return None
    observed = sum(c * c + (n - c) ** 2 - n for c in success_counts) / (subjects * n * (n - 1))
    return (observed - expected) / (1 - expected)


# --- the queue ---------------------------------------------------------------------------------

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


def tally(session: Session, user: User) -> dict[str, int]:
    """`user`'s own standing votes: how many, and how many say success."""
    votes, yes = session.execute(select(func.count(), func.sum(case((Vote.success, 1), else_=0)))
                                 .where(Vote.labeler_id == user.id)).one()
    return {"votes": votes, "success": yes or 0, "failure": votes - (yes or 0)}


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


# --- votes -------------------------------------------------------------------------------------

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
    if locked is None:
        raise Refused("conflict", f"episode {episode_id}: decided; its votes can no longer change")
    if vote.success != success:
        vote.success, vote.updated_at = success, utcnow()
        session.add(VoteEvent(episode_id=episode_id, labeler_id=user.id, actor_id=user.id,
                              action="changed", success=success, round=locked[1]))
    session.flush()
    return vote


def reopen(session: Session, episode_id: int, admin: User, reason: str) -> Label:
    """Withdraw the episode's votes (kept in the audit trail) and queue it for three new ones.
    Refused while a majority-labelled dataset holds the episode: its rewards must not change."""
    request = session.scalar(select(LabelRequest).where(LabelRequest.episode_id == episode_id))
    if request is None:
        raise Refused("missing", f"episode {episode_id}: not in the labeling queue")
    round_ = session.execute(
        update(LabelRequest).where(LabelRequest.id == request.id)
        .values(num_votes=0, round=LabelRequest.round + 1, decided_at=None, updated_at=utcnow())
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
    session.flush()
    return Label(episode_id, 0, 0, round_)


# --- labels and quality ------------------------------------------------------------------------

def episode_label(session: Session, episode_id: int) -> Label | None:
    """The episode's votes so far; None if there is no such episode."""
    if session.get(Episode, episode_id) is None:
        return None
    votes, yes = session.execute(select(func.count(), func.sum(case((Vote.success, 1), else_=0)))
                                 .where(Vote.episode_id == episode_id)).one()
    round_ = session.scalar(select(LabelRequest.round).where(LabelRequest.episode_id == episode_id))
    return Label(episode_id, votes, yes or 0, round_ or 0)


def majority_labels(session: Session, episode_ids: Sequence[int]) -> dict[int, bool]:
    """{episode id: majority} for the decided episodes among `episode_ids` (a label source)."""
    yes = func.sum(case((Vote.success, 1), else_=0))
    rows = session.execute(select(Vote.episode_id, yes).where(Vote.episode_id.in_(list(episode_ids)))
                           .group_by(Vote.episode_id).having(func.count() == VOTES_PER_EPISODE))
    return {episode_id: _decide(count, VOTES_PER_EPISODE) for episode_id, count in rows}


def _votes_by_episode(session: Session) -> tuple[dict[int, list[tuple[str, bool]]], dict[int, bool | None]]:
    """({episode id: [(labeler, vote)]}, {episode id: simulator success}) over all votes."""
    rows = session.execute(select(Vote.episode_id, User.name, Vote.success, Episode.success)
                           .join(User, User.id == Vote.labeler_id).join(Episode, Episode.id == Vote.episode_id)
                           .order_by(Vote.episode_id, Vote.slot))
    votes, truth = defaultdict(list), {}
    for episode_id, labeler, vote, simulator in rows:
        votes[episode_id].append((labeler, vote))
        truth[episode_id] = simulator
    return votes, truth


def _share(hits: Sequence[bool]) -> float | None:
    return sum(hits) / len(hits) if hits else None


def label_stats(session: Session) -> dict:
    """Counts, Fleiss' kappa over decided episodes, the majority's agreement with the
    simulator's ground truth, and per labeler agreement with the majority and the simulator."""
    votes, truth = _votes_by_episode(session)
    decided = {e: vs for e, vs in votes.items() if len(vs) == VOTES_PER_EPISODE}
    majorities = {e: majority([v for _, v in vs]) for e, vs in decided.items()}
    split = sum(1 for vs in decided.values() if len({v for _, v in vs}) > 1)
    per_labeler: dict[str, dict[str, list[bool]]] = defaultdict(lambda: {"all": [], "majority": [], "simulator": []})
    for episode_id, episode_votes in votes.items():
        for labeler, vote in episode_votes:
            mine = per_labeler[labeler]
            mine["all"].append(vote)
            if episode_id in majorities:
                mine["majority"].append(vote == majorities[episode_id])
            if truth[episode_id] is not None:
                mine["simulator"].append(vote == truth[episode_id])
    return {
        "queued": session.scalar(select(func.count()).select_from(LabelRequest)),
        "decided": len(decided),
        "unanimous": len(decided) - split,
        "split": split,
        "fleiss_kappa": fleiss_kappa([sum(v for _, v in vs) for vs in decided.values()]),
        "majority_vs_simulator": _share([m == truth[e] for e, m in majorities.items() if truth[e] is not None]),
        "simulator_compared": sum(1 for e in majorities if truth[e] is not None),
        "labelers": [{"labeler": name, "votes": len(v["all"]), "decided_votes": len(v["majority"]),
                      "agreement_with_majority": _share(v["majority"]),
                      "agreement_with_simulator": _share(v["simulator"])}
                     for name, v in sorted(per_labeler.items())],
    }


def disagreements(session: Session) -> list[dict]:
    """Decided episodes whose votes split 2-1, with who voted what and the ground truth."""
    votes, truth = _votes_by_episode(session)
    split = {e: vs for e, vs in votes.items() if len(vs) == VOTES_PER_EPISODE and len({v for _, v in vs}) > 1}
    rows = session.execute(select(Episode.id, Episode.protocol, LabelRequest.key)
                           .join(LabelRequest, LabelRequest.episode_id == Episode.id)
                           .where(Episode.id.in_(list(split))).order_by(Episode.id))
    return [{"episode_id": episode_id, "protocol": protocol, "key": key,
             "majority": majority([v for _, v in split[episode_id]]), "simulator": truth[episode_id],
             "votes": [{"labeler": name, "success": vote} for name, vote in split[episode_id]]}
            for episode_id, protocol, key in rows]
