"""Looking inside the value functions (the paper's Figs. 4-6), on arrays: Q(s_t, a_t) and
V(s_t) over batches of any length beside G_t, the discounted return-to-go the data realised;
their means with standard errors at each episode's first missed grasp, recovery and
successful grasp; how far Q is from G (calibration); and histograms of Q on shared bin edges.
app/services/analysis.py feeds them from the store.

Batches are padded to PAD_ROWS (an episode's most steps) so that every call hits the same
jitted shapes: only the first call per checkpoint compiles."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np

from vbt_core.data.transitions import returns_to_go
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


def batch_returns(model: Model, batch: dict) -> np.ndarray:
    """G_t of one episode's transitions (in order), at the model's own discount."""
    return returns_to_go(batch["rewards"], batch["masks"], model.config.gamma)


def mean_se(values: list[float]) -> dict:
    """{"mean", "se", "n"}: None where there are too few values for it."""
    n = len(values)
    mean = float(np.mean(values)) if n else None
    se = float(np.std(values, ddof=1) / np.sqrt(n)) if n > 1 else None
    return {"mean": mean, "se": se, "n": n}


def first_key_steps(events: Iterable[tuple[int, int, str]], every_kind: bool = True) -> dict[int, dict[str, int]]:
    """Per episode of `events` (episode, step, kind), the step of its first event of each of
    KEY_KINDS, by episode id; with `every_kind`, episodes lacking a kind are left out."""
    first: dict[int, dict[str, int]] = {}
    for episode, step, kind in events:
        if kind in KEY_KINDS:
            steps = first.setdefault(episode, {})
            steps[kind] = min(step, steps.get(kind, step))
    return {episode: steps for episode, steps in sorted(first.items())
            if len(steps) == len(KEY_KINDS) or not every_kind}


KEY_STEP_PARTS = ("q", "v", "gap", "g", "q_minus_g")


def key_step_values(values: Mapping[int, tuple[np.ndarray, np.ndarray, np.ndarray]],
                    key_steps: Mapping[int, Mapping[str, int]]) -> dict:
    """Per key kind, mean_se of Q, V, Q - V (`gap`), G and Q - G at each episode's key step
    (`key_steps` as first_key_steps gives them, so n is the number of episodes), given each
    episode's (Q, V, G) per step."""
    at: dict[str, dict[str, list[float]]] = {k: {part: [] for part in KEY_STEP_PARTS} for k in KEY_KINDS}
    for episode, steps in key_steps.items():
        q, v, g = values[episode]
        for kind, step in steps.items():
            t = min(step, len(q) - 1)  # an event may sit on the observation after the last action
            row = {"q": q[t], "v": v[t], "gap": q[t] - v[t], "g": g[t], "q_minus_g": q[t] - g[t]}
            for part, value in row.items():
                at[kind][part].append(float(value))
    return {k: {part: mean_se(at[k][part]) for part in KEY_STEP_PARTS} for k in KEY_KINDS}


def calibration(values: Mapping[int, tuple[np.ndarray, np.ndarray, np.ndarray]],
                key_steps: Mapping[int, Mapping[str, int]], bins: int = 10) -> dict:
    """How far Q is from the realised return G: mean Q - G (its bias) and mean |Q - G| over
    every step of the episodes in `values`, the same at each key kind (the episodes of
    `key_steps` that hold it), and Q against G in `bins` equal-width bins of G (a
    reliability diagram: a calibrated critic's mean Q equals its bin's mean G)."""
    q = np.concatenate([values[e][0] for e in values]) if values else np.zeros(0)
    g = np.concatenate([values[e][2] for e in values]) if values else np.zeros(0)

    def errors(q_part, g_part) -> dict:
        diff = np.asarray(q_part) - np.asarray(g_part)
        n = len(diff)
        return {"n": n, "mean_q_minus_g": float(diff.mean()) if n else None,
                "mean_abs_q_minus_g": float(np.abs(diff).mean()) if n else None}

    at = {}
    for kind in KEY_KINDS:
        rows = [(values[e][0][min(s[kind], len(values[e][0]) - 1)], values[e][2][min(s[kind], len(values[e][2]) - 1)])
                for e, s in key_steps.items() if kind in s and e in values]
        at[kind] = errors([r[0] for r in rows], [r[1] for r in rows])
    edges = np.histogram_bin_edges(g if len(g) else [0.0, 1.0], bins=bins)
    which = np.clip(np.digitize(g, edges[1:-1]), 0, bins - 1)
    counts = np.bincount(which, minlength=bins)
    mean_of = lambda x: [float(x[which == b].mean()) if counts[b] else None for b in range(bins)]  # noqa: E731
    return {"episodes": len(values), "overall": errors(q, g), "key_steps": at,
            "bins": {"edges": edges.tolist(), "count": counts.tolist(), "mean_g": mean_of(g), "mean_q": mean_of(q)}}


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
