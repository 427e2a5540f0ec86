"""A/B evaluation results: success rate +- standard error per checkpoint (one trained model:
its dataset version, algorithm, seed and step), from the labelers' majority and from the
simulator's ground truth, side by side. Checkpoints are never pooled here: pooling over
seeds is the reader's choice, made knowingly."""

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
        select(EvaluationEpisode.episode_id, Episode.success, EvaluationEpisode.checkpoint_id)
        .join(Episode, Episode.id == EvaluationEpisode.episode_id)
        .where(EvaluationEpisode.job_id == job_id).order_by(EvaluationEpisode.index)).all()
    labels = majority_labels(session, [r[0] for r in rows])
    groups: dict[int, dict] = defaultdict(lambda: {"sim": [], "labels": []})
    for episode_id, sim_success, checkpoint_id in rows:
        groups[checkpoint_id]["sim"].append(bool(sim_success))
        if episode_id in labels:
            groups[checkpoint_id]["labels"].append(labels[episode_id])
    out = []
    for checkpoint_id, group in sorted(groups.items()):
        checkpoint = session.get(Checkpoint, checkpoint_id)
        labeled, sim = rate(group["labels"]), rate(group["sim"])
        out.append({"checkpoint_id": checkpoint_id, "dataset": checkpoint.dataset,
                    "dataset_version": checkpoint.dataset_version, "algo": checkpoint.algo,
                    "seed": checkpoint.seed, "step": checkpoint.step, "beta": checkpoint.beta,
                    "episodes": len(group["sim"]), "labeled": len(group["labels"]),
                    "success_rate": labeled[0], "success_se": labeled[1],
                    "sim_success_rate": sim[0], "sim_success_se": sim[1]})
    return out
