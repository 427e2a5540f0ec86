"""The `success` job: a success classifier trained on the decided majority labels, measured
on the labels it never saw, registered with a prediction for every complete episode, and the
majorities it confidently contradicts flagged for review.

Nothing is stored until the end: the model's file goes whole into the artifact store, then
its row, its predictions and the re-computed flags go in one transaction. A crash before that leaves the store as it was, and the job runs again."""

from __future__ import annotations

import time
from collections.abc import Callable

import cv2
import numpy as np
from sqlalchemy import and_, select
from sqlalchemy.orm import Session, sessionmaker

from app.artifacts import ArtifactStore
from app.db.flags import flag_episode
from app.db.models import CAMERAS, Episode, Frame, Job, SuccessModel, SuccessPrediction
from app.db.label_quality import share
from app.db.votes import majority_labels
from vbt_core.data.codec import decode_png
from vbt_core.learn.success_model import SuccessConfig, calibration, cross_fit, predict, to_bytes


def final_frames(session: Session, episode_ids: list[int], size: int) -> dict[str, np.ndarray]:
    """{camera: (N, size, size, 3) uint8}: each episode's last observation (what labelers
    judge), in the order of `episode_ids`, resized by OpenCV's area filter (episodes may have
    been recorded at different sizes)."""
    rows = session.execute(select(Frame.episode_id, *(getattr(Frame, c) for c in CAMERAS))
                           .join(Episode, and_(Episode.id == Frame.episode_id, Episode.num_steps == Frame.index))
                           .where(Episode.id.in_(episode_ids)))
    found = {row[0]: row[1:] for row in rows}
    missing = [i for i in episode_ids if i not in found]
    if missing:
        raise LookupError(f"episodes {missing[:5]}: no final frame stored")
    return {camera: np.stack([cv2.resize(decode_png(found[i][c]), (size, size), interpolation=cv2.INTER_AREA)
                              for i in episode_ids])
            for c, camera in enumerate(CAMERAS)}


def held_out_metrics(p: np.ndarray, majority: np.ndarray, simulator: np.ndarray) -> dict:
    """Accuracy and calibration of out-of-fold predictions against the majority and against
    the simulator's verdict (NaN where unknown); the majority's own accuracy beside them."""
    known = ~np.isnan(simulator)
    truth = simulator[known].astype(bool)
    return {"successes": int(majority.sum()),
            "accuracy_vs_majority": share((p > 0.5) == majority),
            "accuracy_vs_simulator": share((p[known] > 0.5) == truth), "simulator_compared": int(known.sum()),
            "majority_vs_simulator": share(majority[known] == truth),
            "calibration_vs_majority": calibration(p, majority),
            "calibration_vs_simulator": calibration(p[known], truth) if known.any() else []}


def train_success_model(sessions: sessionmaker[Session], store: ArtifactStore, job: Job,
                        report: Callable[..., None]) -> SuccessModel:
    config = SuccessConfig(**job.params)
    with sessions() as session:
        verdicts = dict(session.execute(select(Episode.id, Episode.success).where(
            Episode.status == "complete", Episode.trashed_at.is_(None)).order_by(Episode.id)).all())
        labels = majority_labels(session, list(verdicts))
        ids, others = [i for i in verdicts if i in labels], [i for i in verdicts if i not in labels]
        majority = np.array([labels[i] for i in ids], bool)
        size = config.net.image_size
        frames, other_frames = final_frames(session, ids, size), final_frames(session, others, size)
    report(progress=0.1)
    started = time.monotonic()
    fit = cross_fit(frames, majority, config)
    report(progress=0.8)
    p_others = predict(fit.params, other_frames, config) if others else np.zeros(0)
    simulator = np.array([np.nan if verdicts[i] is None else float(verdicts[i]) for i in ids])
    metrics = {**held_out_metrics(fit.out_of_fold, majority, simulator), "predicted": len(others),
               "left_out": int(fit.left_out.sum()),
               "seconds": round(time.monotonic() - started, 1), "config": config.to_dict()}

    key = f"success-models/job-{job.id}.msgpack"
    store.put(key, to_bytes(fit))

    with sessions() as session:
        model = SuccessModel(job_id=job.id, path=key, trained_on=len(ids), metrics=metrics)
        session.add(model)
        session.flush()
        session.add_all(SuccessPrediction(model_id=model.id, episode_id=i, p_success=float(p), out_of_fold=True)
                        for i, p in zip(ids, fit.out_of_fold))
        session.add_all(SuccessPrediction(model_id=model.id, episode_id=i, p_success=float(p), out_of_fold=False)
                        for i, p in zip(others, p_others))
        session.flush()
        flagged = 0
        for i in ids:  # flag_episode flags collected episodes only
            flagged += any(f.name == "model_vs_label" for f in flag_episode(session, i))
        model.metrics = {**metrics, "confident_disagreements": flagged}
        session.commit()
        session.refresh(model)
        session.expunge(model)
    report(progress=1.0, metrics=[model.metrics])
    return model
