"""Seed-aware intervals for the study's claims: bootstrap replicates of a measured quantity
over the study's sources of uncertainty (which seeds were trained, which rollouts or episodes
they met), a percentile interval of those replicates, and the verdict the interval gives.

The sign convention, once for every claim: `verdict` reads an interval of a quantity the
paper says is positive (rate(better) - rate(worse), W1(overfits) - W1(generalises)); a claim
the paper states as negative (Q below V) passes the interval of its negation. Every draw is
from a generator seeded with RNG_SEED, so a report written twice reads the same."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

REPS = 10_000  # replicates of a rate or a key-step gap
W1_REPS = 1_000  # replicates of a Wasserstein-1 distance: each one sorts every Q of a split
LEVEL = 0.95
RNG_SEED = 26  # issue 26: verdicts that count seeds


def fixed_rng() -> np.random.Generator:
    """A generator in the fixed state every interval starts from."""
    return np.random.default_rng(RNG_SEED)


def rate_draws(seeds: Sequence[dict], rng: np.random.Generator, reps: int = REPS) -> np.ndarray:
    """Replicates of one model's success rate from its per-seed rows ({"successes", "rollouts"}).

    Two draws per replicate, one per source of uncertainty: the model's seeds resampled with
    replacement (the runs, as rliable's stratified bootstrap resamples them), then each drawn
    seed's rate from Beta(k + 1, n - k + 1), its rollouts resampled the Bayesian way under a
    uniform prior (resampling the rollouts themselves would give 0 of n or n of n no spread at
    all). A replicate is the mean of its seeds' rates: each seed weighs the same."""
    k = np.array([s["successes"] for s in seeds])
    n = np.array([s["rollouts"] for s in seeds])
    drawn = rng.integers(len(seeds), size=(reps, len(seeds)))
    return rng.beta(k[drawn] + 1, n[drawn] - k[drawn] + 1).mean(axis=1)


def gap_draws(per_seed_episode_values: np.ndarray, rng: np.random.Generator, reps: int = REPS) -> np.ndarray:
    """Replicates of a mean over (seeds, episodes), e.g. Q - V per seed on the same held-out
    episodes: seeds and, independently, episodes resampled with replacement; a replicate is
    the mean over the drawn cells."""
    values = np.asarray(per_seed_episode_values, dtype=float)
    seeds = rng.integers(values.shape[0], size=(reps, values.shape[0]))
    episodes = rng.integers(values.shape[1], size=(reps, values.shape[1]))
    return values[seeds[:, :, None], episodes[:, None, :]].mean(axis=(1, 2))


def distance_draws(train: Sequence[np.ndarray], heldout: Sequence[np.ndarray],
                   distance: Callable[[np.ndarray, np.ndarray], float], rng: np.random.Generator,
                   reps: int = W1_REPS) -> np.ndarray:
    """Replicates of distance(train values, held-out values), each split's episodes (one array
    of values each) resampled with replacement: whole episodes, since an episode's steps are
    not independent of each other."""
    def resample(episodes: Sequence[np.ndarray]) -> np.ndarray:
        return np.concatenate([episodes[i] for i in rng.integers(len(episodes), size=len(episodes))])

    return np.array([distance(resample(train), resample(heldout)) for _ in range(reps)])


def interval(draws: np.ndarray) -> tuple[float, float]:
    """The central LEVEL percentile interval of the replicates."""
    low, high = np.percentile(draws, [50 * (1 - LEVEL), 50 * (1 + LEVEL)])
    return float(low), float(high)


def verdict(low: float, high: float) -> str:
    """The verdict on a quantity the paper says is positive, from its interval [low, high]."""
    if low > 0:
        return "holds"
    if high < 0:
        return "does not hold"
    return "undetermined"


def seeds_needed(seed_sd: float, difference: float, z_alpha: float = 1.96, z_beta: float = 0.84) -> int:
    """Seeds per model for a two-sided 5% test to call `difference` between two models' mean
    seed rates with 80% power, given the seed-to-seed standard deviation of a seed's rate."""
    return math.ceil(2 * seed_sd ** 2 * (z_alpha + z_beta) ** 2 / difference ** 2)
