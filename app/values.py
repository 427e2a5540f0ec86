"""Looking inside the value functions (the paper's Figs. 4-6): Q(s_t, a_t) and V(s_t) over an
episode, their means at the key steps over held-out VBT episodes, and Q histograms on train
versus held-out transitions.

Batches are padded to PAD_ROWS (an episode's most steps) so that every call hits the same
jitted shapes: only the first call per checkpoint compiles."""

from __future__ import annotations

from collections import OrderedDict
from threading import Lock

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.db.loading import load_transitions
from app.db.models import Checkpoint, Episode, KeyEvent
from app.db.queries import dataset_episode_ids, get_dataset
from vbt_core.learn import Model, load_model
from vbt_core.protocols.events import MISSED_GRASP, RECOVERY_OPEN, SUCCESSFUL_GRASP

PAD_ROWS = 100
KEY_KINDS = (MISSED_GRASP, RECOVERY_OPEN, SUCCESSFUL_GRASP)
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


def _pad(tree, rows: int):
    if isinstance(tree, dict):
        return {k: _pad(v, rows) for k, v in tree.items()}
    extra = rows - len(tree)
    return np.concatenate([tree, np.repeat(tree[-1:], extra, axis=0)]) if extra > 0 else tree


def batch_values(model: Model, batch: dict) -> tuple[np.ndarray, np.ndarray]:
    """Q(s, a) and V(s) for every transition of `batch`, PAD_ROWS at a time."""
    qs, vs = [], []
    for start in range(0, len(batch["actions"]), PAD_ROWS):
        rows = slice(start, start + PAD_ROWS)
        obs = _pad({k: v[rows] for k, v in batch["observations"].items()}, PAD_ROWS)
        actions = batch["actions"][rows]
        n = len(actions)
        qs.append(model.q(obs, _pad(actions, PAD_ROWS))[:n])
        vs.append(model.v(obs)[:n])
    return np.concatenate(qs), np.concatenate(vs)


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


def _stats(values: list[float]) -> dict:
    n = len(values)
    mean = float(np.mean(values)) if n else None
    se = float(np.std(values, ddof=1) / np.sqrt(n)) if n > 1 else None
    return {"mean": mean, "se": se, "n": n}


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
    at: dict[str, dict[str, list[float]]] = {k: {"q": [], "v": []} for k in KEY_KINDS}
    if ids:
        data, model = _transitions(session, ids), model_of(checkpoint)
        events = session.execute(select(KeyEvent.episode_id, KeyEvent.step, KeyEvent.kind)
                                 .where(KeyEvent.episode_id.in_(ids), KeyEvent.kind.in_(KEY_KINDS))).all()
        values = {i: batch_values(model, data.episode(i)) for i in ids}
        for episode_id, step, kind in events:
            q, v = values[episode_id]
            t = min(step, len(q) - 1)  # an event may sit on the observation after the last action
            at[kind]["q"].append(float(q[t]))
            at[kind]["v"].append(float(v[t]))
    return {"checkpoint_id": checkpoint.id, "dataset": dataset, "episodes": len(ids),
            "key_steps": {k: {"q": _stats(at[k]["q"]), "v": _stats(at[k]["v"])} for k in KEY_KINDS}}


def q_histograms(session: Session, checkpoint: Checkpoint, bins: int = 30) -> dict:
    """Q over the checkpoint's training transitions and its dataset's held-out ones, on
    shared bin edges (densities, so splits of different sizes compare)."""
    found = get_dataset(session, checkpoint.dataset, checkpoint.dataset_version)
    model, q = model_of(checkpoint), {}
    for split in ("train", "heldout"):
        ids = dataset_episode_ids(session, found.id, split)[:HISTOGRAM_MAX_EPISODES]
        if ids:
            data = _transitions(session, ids)
            q[split] = batch_values(model, data.batch(np.arange(len(data))))[0]
        else:
            q[split] = np.zeros(0)
    both = np.concatenate(list(q.values()))
    edges = np.histogram_bin_edges(both if len(both) else [0.0, 1.0], bins=bins)
    out = {"checkpoint_id": checkpoint.id, "edges": edges.tolist()}
    for split, values in q.items():
        counts = np.histogram(values, bins=edges)[0]
        out[split] = {"counts": counts.tolist(), "n": int(len(values)),
                      "density": (counts / max(1, len(values))).tolist(),
                      "mean": float(values.mean()) if len(values) else None}
    return out
