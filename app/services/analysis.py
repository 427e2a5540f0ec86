"""The value functions over stored episodes (the paper's Figs. 4-6), for the research routes
and the cockpit: Q and V over an episode, the key-step summary of several checkpoints over one
set of held-out VBT episodes, train versus held-out Q histograms; the arithmetic is
vbt_core.learn.analysis."""

from __future__ import annotations

from collections import OrderedDict
from threading import Lock

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.artifacts import checkpoint_workdir
from app.db.loading import load_transitions
from app.db.models import Checkpoint, Dataset, DatasetEpisode, Episode, KeyEvent
from app.db.queries import dataset_episode_ids, get_dataset
from vbt_core.learn import ALGORITHMS, Model, load_model
from vbt_core.learn.analysis import (batch_returns, batch_values, calibration, first_key_steps, histograms,
                                     key_step_values)
from vbt_core.protocols.vbt import VBTProtocol

CACHED_MODELS = 4
CACHED_RESULTS = 16
# Episodes loaded at once: peak memory stays a chunk's frames (about 4 MB an episode at 96 px)
# however large the dataset (bench/analysis.py measures it).
CHUNK_EPISODES = 8

_models: OrderedDict[tuple[str, int], Model] = OrderedDict()
_results: OrderedDict[tuple, object] = OrderedDict()
_lock = Lock()


def _cached(key: tuple, compute):
    """compute(), kept for the next same request: checkpoints and dataset versions never
    change, so neither do values over them."""
    with _lock:
        if key in _results:
            _results.move_to_end(key)
            return _results[key]
    value = compute()
    with _lock:
        _results[key] = value
        while len(_results) > CACHED_RESULTS:
            _results.popitem(last=False)
    return value


def episodes_values(session: Session, models: list[Model], episode_ids: list[int]) -> list[dict[int, tuple]]:
    """Per model, {episode id: (Q, V, G)} over `episode_ids`, CHUNK_EPISODES episodes loaded at
    once; G is the return-to-go of the stored (simulator) rewards at the model's discount."""
    out: list[dict[int, tuple]] = [{} for _ in models]
    for start in range(0, len(episode_ids), CHUNK_EPISODES):
        chunk = episode_ids[start:start + CHUNK_EPISODES]
        data = transitions_of(session, chunk)
        for values, model in zip(out, models):
            for episode_id in chunk:
                batch = data.episode(episode_id)
                values[episode_id] = (*batch_values(model, batch), batch_returns(model, batch))
    return out


def model_of(checkpoint: Checkpoint) -> Model:
    """The checkpoint's model, from a small in-process cache (loading and compiling are slow)."""
    key = (checkpoint.path, checkpoint.step, checkpoint.artifact)
    with _lock:
        if key not in _models:
            _models[key] = load_model(checkpoint_workdir(checkpoint), checkpoint.step)
            while len(_models) > CACHED_MODELS:
                _models.popitem(last=False)
        _models.move_to_end(key)
        return _models[key]


def transitions_of(session: Session, episode_ids: list[int]):
    """The episodes' transitions, rewarded by the simulator's success."""
    success = dict(session.execute(select(Episode.id, Episode.success).where(Episode.id.in_(episode_ids))).all())
    return load_transitions(session, episode_ids, {i: bool(s) for i, s in success.items()})


def episode_values(session: Session, checkpoint: Checkpoint, episode_id: int) -> dict:
    """{"q", "v", "g", "key_events", "num_steps"}: one Q, V and return-to-go G per step."""
    episode = session.get(Episode, episode_id)
    if episode is None or episode.status != "complete":
        raise LookupError(f"episode {episode_id}: no such complete episode")
    [values] = episodes_values(session, [model_of(checkpoint)], [episode_id])
    q, v, g = values[episode_id]
    return {"episode_id": episode_id, "checkpoint_id": checkpoint.id, "num_steps": len(q),
            "q": q.tolist(), "v": v.tolist(), "g": g.tolist(), "gamma": model_of(checkpoint).config.gamma,
            "key_events": [{"step": e.step, "kind": e.kind} for e in episode.key_events]}


def latest_checkpoint_with_q(session: Session) -> Checkpoint | None:
    """The newest checkpoint whose algorithm learns a Q (BC learns none)."""
    with_q = [name for name, algorithm in ALGORITHMS.items() if algorithm.learns_q]
    return session.scalar(select(Checkpoint).where(Checkpoint.algo.in_(with_q))
                          .order_by(Checkpoint.id.desc()).limit(1))


def newest_episode_values(session: Session, episode_id: int) -> dict | None:
    """episode_values under latest_checkpoint_with_q, with a line naming it; None before any."""
    checkpoint = latest_checkpoint_with_q(session)
    if checkpoint is None:
        return None
    values = episode_values(session, checkpoint, episode_id)
    values["checkpoint"] = f"{checkpoint.algo} on {checkpoint.dataset} v{checkpoint.dataset_version}, " \
                           f"step {checkpoint.step}"
    return values


class TrainingOverlap(Exception):
    """The episode set asked for holds episodes a compared checkpoint was trained on."""


def key_step_episodes(session: Session, dataset: Dataset) -> dict[int, dict[str, int]]:
    """The dataset's held-out `vbt` episodes that hold all three key events, each with the step
    of its first event of each kind (first_key_steps)."""
    events = session.execute(select(KeyEvent.episode_id, KeyEvent.step, KeyEvent.kind)
                             .join(Episode, Episode.id == KeyEvent.episode_id)
                             .join(DatasetEpisode, DatasetEpisode.episode_id == Episode.id)
                             .where(DatasetEpisode.dataset_id == dataset.id, DatasetEpisode.split == "heldout",
                                    Episode.protocol == VBTProtocol.name)).all()
    return first_key_steps(events)


def check_not_trained_on(session: Session, checkpoints: list[Checkpoint], episode_ids: list[int],
                         what: str) -> None:
    """TrainingOverlap if any checkpoint trained on any of `episode_ids` (`what` names them)."""
    for checkpoint in checkpoints:
        trained = get_dataset(session, checkpoint.dataset, checkpoint.dataset_version)
        overlap = set(episode_ids) & set(dataset_episode_ids(session, trained.id, "train"))
        if overlap:
            raise TrainingOverlap(f"checkpoint {checkpoint.id} was trained on {len(overlap)} of the "
                                  f"{len(episode_ids)} {what}")


def key_step_comparison(session: Session, checkpoints: list[Checkpoint], dataset: str | None = None,
                        version: int | None = None) -> list[dict]:
    """Mean Q and V (with standard errors) at the first missed grasp, recovery and successful
    grasp, per checkpoint, all over one episode set: key_step_episodes of `dataset` (default:
    the first checkpoint's own version). TrainingOverlap if a checkpoint trained on any of them."""
    first = checkpoints[0]
    if dataset is None:
        dataset = first.dataset
    if dataset == first.dataset and version is None:
        version = first.dataset_version
    found = get_dataset(session, dataset, version)
    key_steps = key_step_episodes(session, found)
    ids = list(key_steps)
    check_not_trained_on(session, checkpoints, ids, f"key-step episodes of {found.name} v{found.version}")

    def compute() -> list[dict]:
        per_model = episodes_values(session, [model_of(c) for c in checkpoints], ids)
        return [{"checkpoint_id": c.id, "dataset": found.name, "version": found.version, "episodes": len(ids),
                 "episode_ids": ids, "key_steps": key_step_values(values, key_steps)}
                for c, values in zip(checkpoints, per_model)]

    return _cached((str(session.get_bind().url), "key-steps", tuple(c.id for c in checkpoints), found.id), compute)


def checkpoint_calibration(session: Session, checkpoint: Checkpoint, dataset: str | None = None,
                           version: int | None = None, bins: int = 10) -> dict:
    """`calibration` of the checkpoint's Q against the realised return over the held-out
    episodes of `dataset` (default: the checkpoint's own version), at each key kind's first
    event where an episode has one. TrainingOverlap if it trained on any of them."""
    if dataset is None:
        dataset = checkpoint.dataset
    if dataset == checkpoint.dataset and version is None:
        version = checkpoint.dataset_version
    found = get_dataset(session, dataset, version)
    ids = dataset_episode_ids(session, found.id, "heldout")
    if not ids:
        raise LookupError(f"dataset {found.name} v{found.version}: holds no held-out episode")
    check_not_trained_on(session, [checkpoint], ids, f"held-out episodes of {found.name} v{found.version}")

    def compute() -> dict:
        model = model_of(checkpoint)
        [values] = episodes_values(session, [model], ids)
        events = session.execute(select(KeyEvent.episode_id, KeyEvent.step, KeyEvent.kind)
                                 .where(KeyEvent.episode_id.in_(ids))).all()
        return {"checkpoint_id": checkpoint.id, "dataset": found.name, "version": found.version,
                "gamma": model.config.gamma,
                **calibration(values, first_key_steps(events, every_kind=False), bins)}

    return _cached((str(session.get_bind().url), "calibration", checkpoint.id, found.id, bins), compute)


def split_episode_q_values(session: Session, checkpoint: Checkpoint) -> dict[str, list[np.ndarray]]:
    """Q over each training episode of the checkpoint and each held-out one of its dataset,
    one array an episode (so that the episodes can be resampled), CHUNK_EPISODES at a time."""
    found = get_dataset(session, checkpoint.dataset, checkpoint.dataset_version)

    def compute() -> dict[str, list[np.ndarray]]:
        q = {}
        for split in ("train", "heldout"):
            ids = dataset_episode_ids(session, found.id, split)
            [values] = episodes_values(session, [model_of(checkpoint)], ids)
            q[split] = [values[i][0] for i in ids]
        return q

    return _cached((str(session.get_bind().url), "split-episode-q", checkpoint.id), compute)


def split_q_values(session: Session, checkpoint: Checkpoint) -> dict[str, np.ndarray]:
    """Q over every training transition of the checkpoint and over every held-out one of its
    dataset (split_episode_q_values, concatenated)."""
    def compute() -> dict[str, np.ndarray]:
        return {split: np.concatenate(episodes) if episodes else np.zeros(0)
                for split, episodes in split_episode_q_values(session, checkpoint).items()}

    return _cached((str(session.get_bind().url), "split-q", checkpoint.id), compute)


def q_histograms(session: Session, checkpoint: Checkpoint, bins: int = 30) -> dict:
    """split_q_values on shared bin edges."""
    return {"checkpoint_id": checkpoint.id, **histograms(split_q_values(session, checkpoint), bins)}
