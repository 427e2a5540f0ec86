"""How good the labels are: agreement with the majority and with the simulator, Fleiss' kappa,
and the decided episodes whose votes split 2-1 (what an admin may reopen)."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.db.models import VOTES_PER_EPISODE, Episode, LabelRequest, User, Vote
from app.db.votes import majority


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


def share(hits: Sequence[bool]) -> float | None:
    """The share of true among `hits` (a list or a numpy array); None when there are none."""
    return float(sum(hits)) / len(hits) if len(hits) else None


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
        "majority_vs_simulator": share([m == truth[e] for e, m in majorities.items() if truth[e] is not None]),
        "simulator_compared": sum(1 for e in majorities if truth[e] is not None),
        "labelers": [{"labeler": name, "votes": len(v["all"]), "decided_votes": len(v["majority"]),
                      "agreement_with_majority": share(v["majority"]),
                      "agreement_with_simulator": share(v["simulator"])}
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
