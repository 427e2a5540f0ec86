"""Looking inside the value functions (the paper's Figs. 4-6), on arrays: Q(s_t, a_t) and
V(s_t) over batches of any length, their means with standard errors at each episode's first
missed grasp, recovery and successful grasp, and histograms of Q on shared bin edges.
app/services/analysis.py feeds them from the store.

Batches are padded to PAD_ROWS (an episode's most steps) so that every call hits the same
jitted shapes: only the first call per checkpoint compiles."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np

from vbt_core.learn.model import Model
from vbt_core.protocols.events import MISSED_GRASP, RECOVERY_OPEN, SUCCESSFUL_GRASP

PAD_ROWS = 100
KEY_KINDS = (MISSED_GRASP, RECOVERY_OPEN, SUCCESSFUL_GRASP)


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


def mean_se(values: list[float]) -> dict:
    """{"mean", "se", "n"}: None where there are too few values for it."""
    n = len(values)
    mean = float(np.mean(values)) if n else None
    se = float(np.std(values, ddof=1) / np.sqrt(n)) if n > 1 else None
    return {"mean": mean, "se": se, "n": n}


def first_key_steps(events: Iterable[tuple[int, int, str]]) -> dict[int, dict[str, int]]:
    """Per episode whose `events` (episode, step, kind) hold all of KEY_KINDS, the step of its
    first event of each kind, by episode id; episodes lacking a kind are left out."""
    first: dict[int, dict[str, int]] = {}
    for episode, step, kind in events:
        if kind in KEY_KINDS:
            steps = first.setdefault(episode, {})
            steps[kind] = min(step, steps.get(kind, step))
    return {episode: steps for episode, steps in sorted(first.items()) if len(steps) == len(KEY_KINDS)}


def key_step_values(values: Mapping[int, tuple[np.ndarray, np.ndarray]],
                    key_steps: Mapping[int, Mapping[str, int]]) -> dict:
    """Per key kind, mean_se of Q, of V and of Q - V at each episode's key step (`key_steps`
    as first_key_steps gives them, so n is the number of episodes), given each episode's
    (Q, V) per step."""
    at: dict[str, dict[str, list[float]]] = {k: {"q": [], "v": [], "gap": []} for k in KEY_KINDS}
    for episode, steps in key_steps.items():
        q, v = values[episode]
        for kind, step in steps.items():
            t = min(step, len(q) - 1)  # an event may sit on the observation after the last action
            at[kind]["q"].append(float(q[t]))
            at[kind]["v"].append(float(v[t]))
            at[kind]["gap"].append(float(q[t] - v[t]))
    return {k: {part: mean_se(at[k][part]) for part in ("q", "v", "gap")} for k in KEY_KINDS}


def histograms(values: Mapping[str, np.ndarray], bins: int) -> dict:
    """{"edges", and per name {"counts", "n", "density", "mean"}}: the named samples on shared
    bin edges, with densities, so samples of different sizes compare."""
    both = np.concatenate(list(values.values()))
    edges = np.histogram_bin_edges(both if len(both) else [0.0, 1.0], bins=bins)
    out = {"edges": edges.tolist()}
    for name, sample in values.items():
        counts = np.histogram(sample, bins=edges)[0]
        out[name] = {"counts": counts.tolist(), "n": int(len(sample)),
                     "density": (counts / max(1, len(sample))).tolist(),
                     "mean": float(sample.mean()) if len(sample) else None}
    return out
