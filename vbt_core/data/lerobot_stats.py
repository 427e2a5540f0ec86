"""Feature statistics as LeRobot keeps them (its `compute_stats.py`): per episode min, max,
mean, std, count and the 1/10/50/90/99% quantiles, aggregated over episodes the way its
`aggregate_stats` does (count-weighted mean, pooled variance, the outer envelope of quantiles).

Images get per-channel statistics of shape (3, 1, 1) scaled to [0, 1], from a few frames per
episode, as LeRobot samples them too: decoding every frame would cost export more than the
statistics are worth (they normalise inputs, nothing more).
"""

from __future__ import annotations

import numpy as np

QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}
IMAGE_STATS_FRAMES = 10

Stats = dict[str, np.ndarray]


def feature_stats(values: np.ndarray) -> Stats:
    """Statistics over the first axis of (N,) or (N, D) values; shapes (1,) or (D,)."""
    values = np.asarray(values, dtype=np.float64)
    values = values.reshape(len(values), -1)
    stats = {"min": values.min(0), "max": values.max(0), "mean": values.mean(0), "std": values.std(0),
             "count": np.array([len(values)])}
    stats.update({name: np.quantile(values, q, axis=0) for name, q in QUANTILES.items()})
    return stats


def image_stats(frames: np.ndarray) -> Stats:
    """Per-channel statistics of uint8 (N, H, W, 3) frames, in [0, 1], shaped (3, 1, 1); from
    each channel's histogram of 256 levels, exact and far cheaper than sorting the pixels."""
    pixels = frames.reshape(-1, frames.shape[-1])
    histograms = np.stack([np.bincount(pixels[:, c], minlength=256) for c in range(pixels.shape[1])])
    levels = np.arange(256, dtype=np.float64)
    mean = histograms @ levels / len(pixels)
    cdf = np.cumsum(histograms, axis=1) / len(pixels)
    present = histograms > 0
    stats = {"min": present.argmax(1).astype(np.float64), "max": 255.0 - present[:, ::-1].argmax(1),
             "mean": mean, "std": np.sqrt(np.maximum(histograms @ levels**2 / len(pixels) - mean**2, 0.0))}
    stats.update({name: (cdf >= q).argmax(1).astype(np.float64) for name, q in QUANTILES.items()})
    stats = {name: (value / 255.0).reshape(-1, 1, 1) for name, value in stats.items()}
    stats["count"] = np.array([len(frames)])
    return stats


def image_sample(num_frames: int) -> np.ndarray:
    """Which of an episode's frames image statistics read: evenly spread, both ends included."""
    return np.unique(np.round(np.linspace(0, num_frames - 1, min(num_frames, IMAGE_STATS_FRAMES))).astype(int))


def aggregate(per_episode: list[Stats]) -> Stats:
    """One feature's statistics over episodes."""
    counts = np.stack([s["count"] for s in per_episode]).astype(np.float64)
    means = np.stack([s["mean"] for s in per_episode])
    weights = counts.reshape(counts.shape + (1,) * (means.ndim - counts.ndim))
    total = counts.sum(0)
    mean = (means * weights).sum(0) / total
    variance = ((np.stack([s["std"] for s in per_episode]) ** 2 + (means - mean) ** 2) * weights).sum(0) / total
    stats = {"min": np.stack([s["min"] for s in per_episode]).min(0),
             "max": np.stack([s["max"] for s in per_episode]).max(0),
             "mean": mean, "std": np.sqrt(variance), "count": total.astype(np.int64)}
    for name, q in QUANTILES.items():
        values = np.stack([s[name] for s in per_episode])
        stats[name] = values.min(0) if q <= 0.5 else values.max(0)
    return stats


def as_json(stats: dict[str, Stats]) -> dict[str, dict[str, list]]:
    return {feature: {name: value.tolist() for name, value in s.items()} for feature, s in stats.items()}
