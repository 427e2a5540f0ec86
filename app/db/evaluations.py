"""A/B evaluation results: success rate +- standard error per (dataset, algorithm), from the
labelers' majority and from the simulator's ground truth, side by side."""

from __future__ import annotations

import math
from collections import defaultdict

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.db.models import Checkpoint, Episode, EvaluationEpisode
from app.db.votes import majority_labels


def rate(successes: list[bool]) -> tuple[float | None, float | None]:
    """Share of successes and its binomial standard error sqrt(p (1 - p) / n)."""
    if not successes:
        return None, None
    p = sum(successes) / len(successes)
    return p, math.sqrt(p * (1 - p) / len(successes))


def evaluation_results(session: Session, job_id: int) -> list[dict]:
    rows = session.execute(
        select(EvaluationEpisode.episode_id, Episode.success, Checkpoint.id, Checkpoint.dataset, Checkpoint.algo)
        .join(Episode, Episode.id == EvaluationEpisode.episode_id)
        .join(Checkpoint, Checkpoint.id == EvaluationEpisode.checkpoint_id)
        .where(EvaluationEpisode.job_id == job_id).order_by(EvaluationEpisode.index)).all()
    labels = majority_labels(session, [r[0] for r in rows])
    groups: dict[tuple[str, str], dict] = defaultdict(lambda: {"checkpoints": set(), "sim": [], "labels": []})
    for episode_id, sim_success, checkpoint_id, dataset, algo in rows:
        group = groups[(dataset, algo)]
        group["checkpoints"].add(checkpoint_id)
        group["sim"].append(bool(sim_success))
        if episode_id in labels:
            group["labels"].append(labels[episode_id])
    out = []
    for (dataset, algo), group in sorted(groups.items()):
        labeled, sim = rate(group["labels"]), rate(group["sim"])
        out.append({"dataset": dataset, "algo": algo, "checkpoint_ids": sorted(group["checkpoints"]),
                    "episodes": len(group["sim"]), "labeled": len(group["labels"]),
                    "success_rate": labeled[0], "success_se": labeled[1],
                    "sim_success_rate": sim[0], "sim_success_se": sim[1]})
    return out
