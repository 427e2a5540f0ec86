"""The value functions over stored episodes (the paper's Figs. 4-6), for the research routes
and the cockpit: Q and V over an episode, the key-step summary over held-out VBT episodes,
train versus held-out Q histograms; the arithmetic is vbt_core.learn.analysis."""

from __future__ import annotations

from collections import OrderedDict
from threading import Lock

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.db.loading import load_transitions
from app.db.models import Checkpoint, Episode, KeyEvent
from app.db.queries import dataset_episode_ids, get_dataset
from vbt_core.learn import ALGORITHMS, Model, load_model
from vbt_core.learn.analysis import KEY_KINDS, batch_values, histograms, key_step_values

CACHED_MODELS = 4
HISTOGRAM_MAX_EPISODES = 50

_models: OrderedDict[tuple[str, int], Model] = OrderedDict()
_lock = Lock()


def model_of(checkpoint: Checkpoint) -> Model:
    """The checkpoint's model, from a small in-process cache (loading and compiling are slow)."""
    key = (checkpoint.path, checkpoint.step)
    with _lock:
        if key not in _models:
            _models[key] = load_model(checkpoint.path, checkpoint.step)
            while len(_models) > CACHED_MODELS:
                _models.popitem(last=False)
        _models.move_to_end(key)
        return _models[key]


def _transitions(session: Session, episode_ids: list[int]):
    success = dict(session.execute(select(Episode.id, Episode.success).where(Episode.id.in_(episode_ids))).all())
    return load_transitions(session, episode_ids, {i: bool(s) for i, s in success.items()})


def episode_values(session: Session, checkpoint: Checkpoint, episode_id: int) -> dict:
    """{"q", "v", "key_events", "num_steps"}: one Q and one V per step of the episode."""
    episode = session.get(Episode, episode_id)
    if episode is None or episode.status != "complete":
        raise LookupError(f"episode {episode_id}: no such complete episode")
    q, v = batch_values(model_of(checkpoint), _transitions(session, [episode_id]).episode(episode_id))
    return {"episode_id": episode_id, "checkpoint_id": checkpoint.id, "num_steps": len(q),
            "q": q.tolist(), "v": v.tolist(),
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


def heldout_vbt_episodes(session: Session, dataset: str, version: int | None) -> list[int]:
    """The dataset's held-out episodes that carry key events (the VBT-style ones)."""
    found = get_dataset(session, dataset, version)
    ids = dataset_episode_ids(session, found.id, "heldout")
    with_events = set(session.scalars(select(KeyEvent.episode_id).where(KeyEvent.episode_id.in_(ids),
                                                                        KeyEvent.kind.in_(KEY_KINDS))))
    return [i for i in ids if i in with_events]


def key_step_summary(session: Session, checkpoint: Checkpoint, dataset: str | None = None,
                     version: int | None = None) -> dict:
    """Mean Q and V (with standard errors) at each key step, over held-out VBT episodes of
    `dataset` (default: the checkpoint's own)."""
    dataset = dataset or checkpoint.dataset
    version = version if dataset != checkpoint.dataset or version else checkpoint.dataset_version
    ids = heldout_vbt_episodes(session, dataset, version)
    values, events = {}, []
    if ids:
        data, model = _transitions(session, ids), model_of(checkpoint)
        events = session.execute(select(KeyEvent.episode_id, KeyEvent.step, KeyEvent.kind)
                                 .where(KeyEvent.episode_id.in_(ids), KeyEvent.kind.in_(KEY_KINDS))).all()
        values = {i: batch_values(model, data.episode(i)) for i in ids}
    return {"checkpoint_id": checkpoint.id, "dataset": dataset, "episodes": len(ids),
            "key_steps": key_step_values(values, events)}


def q_histograms(session: Session, checkpoint: Checkpoint, bins: int = 30) -> dict:
    """Q over the checkpoint's training transitions and its dataset's held-out ones (at most
    HISTOGRAM_MAX_EPISODES of each), on shared bin edges."""
    found = get_dataset(session, checkpoint.dataset, checkpoint.dataset_version)
    model, q = model_of(checkpoint), {}
    for split in ("train", "heldout"):
        ids = dataset_episode_ids(session, found.id, split)[:HISTOGRAM_MAX_EPISODES]
        if ids:
            data = _transitions(session, ids)
            q[split] = batch_values(model, data.batch(np.arange(len(data))))[0]
        else:
            q[split] = np.zeros(0)
    return {"checkpoint_id": checkpoint.id, **histograms(q, bins)}
