"""Datasets the way the paper compares them: equal size in steps, mixtures by share of steps,
and a held-out split by whole episodes. Pure functions over episode summaries, seeded."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

SHARE_TOLERANCE = 1e-3  # "0.333,0.333,0.334" is a fine way to say thirds


@dataclass(frozen=True)
class EpisodeSummary:
    id: int
    protocol: str
    num_steps: int


@dataclass(frozen=True)
class DatasetPlan:
    """Which episodes a dataset holds. Whole episodes only (the final transition carries the
    success reward), so a component's steps land within half an episode of its budget."""

    train: tuple[int, ...]
    heldout: tuple[int, ...]
    steps_by_protocol: dict[str, int]
    train_steps: int
    heldout_steps: int

    def to_dict(self) -> dict:
        return asdict(self)


def parse_mix(items: Iterable[str], allowed: Sequence[str] | None = None) -> dict[str, float]:
    """["coverage=0.5", "success=0.5"] or ["coverage=0.5,success=0.5"] -> {protocol: share}.
    Shares must be in (0, 1] and sum to 1."""
    mix: dict[str, float] = {}
    for item in items:
        for part in filter(None, (p.strip() for p in item.split(","))):
            name, sep, value = part.partition("=")
            name = name.strip()
            if not sep or not name:
                raise ValueError(f"mix: expected PROTOCOL=SHARE, got {part!r}")
            if allowed is not None and name not in allowed:
                raise ValueError(f"mix: unknown protocol {name!r}; allowed: {', '.join(allowed)}")
            if name in mix:
                raise ValueError(f"mix: protocol {name!r} given twice")
            try:
                mix[name] = float(value)
            except ValueError:
                raise ValueError(f"mix: share of {name!r} must be a number in (0, 1], "
                                 f"got {value!r}") from None
    return check_mix(mix)


def check_mix(mix: Mapping[str, float]) -> dict[str, float]:
    """The mix if every share is in (0, 1] and they sum to 1; ValueError naming the field."""
    if not mix:
        raise ValueError("mix: give at least one PROTOCOL=SHARE, e.g. vbt=1.0")
    for name, share in mix.items():
        if not 0.0 < share <= 1.0:
            raise ValueError(f"mix: share of {name!r} must be in (0, 1], got {share}")
    total = sum(mix.values())
    if abs(total - 1.0) > SHARE_TOLERANCE:
        raise ValueError(f"mix: shares must sum to 1, got {total:g}")
    return dict(mix)


def select_steps(episodes: Sequence[EpisodeSummary], budget: int,
                 rng: np.random.Generator) -> list[EpisodeSummary]:
    """Whole episodes in a random order, each taken unless it would overshoot `budget` by more
    than stopping short of it would miss; at least one, so no component comes out empty."""
    chosen, total = [], 0
    for i in rng.permutation(len(episodes)):
        if total >= budget:
            break
        episode = episodes[i]
        if chosen and total + episode.num_steps - budget > budget - total:
            continue
        chosen.append(episode)
        total += episode.num_steps
    return chosen


def split_heldout(episodes: Sequence[EpisodeSummary], fraction: float,
                  rng: np.random.Generator) -> tuple[list[EpisodeSummary], list[EpisodeSummary]]:
    """(train, heldout) by whole episodes; any fraction > 0 holds out at least one episode and
    always leaves one to train on."""
    if fraction <= 0.0 or len(episodes) < 2:
        return list(episodes), []
    count = min(max(1, round(fraction * len(episodes))), len(episodes) - 1)
    order = rng.permutation(len(episodes))
    held = set(order[:count].tolist())
    return ([e for i, e in enumerate(episodes) if i not in held],
            [e for i, e in enumerate(episodes) if i in held])


def plan_dataset(episodes: Iterable[EpisodeSummary], mix: dict[str, float], steps: int,
                 holdout: float = 0.0, seed: int = 0) -> DatasetPlan:
    """Pick episodes for a dataset of about `steps` steps, `mix[p]` of them from protocol p,
    and hold out `holdout` of each component's episodes (stratified, so train keeps the mix).
    Raises ValueError naming the field when the request cannot be met."""
    if steps < 1:
        raise ValueError(f"steps: expected >= 1, got {steps}")
    if not 0.0 <= holdout < 1.0:
        raise ValueError(f"holdout: expected 0 <= holdout < 1, got {holdout}")
    pool: dict[str, list[EpisodeSummary]] = {}
    for episode in sorted(episodes, key=lambda e: e.id):
        pool.setdefault(episode.protocol, []).append(episode)
    rng = np.random.default_rng(seed)
    train: list[EpisodeSummary] = []
    heldout: list[EpisodeSummary] = []
    steps_by_protocol: dict[str, int] = {}
    for protocol in sorted(mix):
        budget = round(mix[protocol] * steps)
        component = pool.get(protocol, [])
        available = sum(e.num_steps for e in component)
        if not component or available < budget:  # a share too small for one step still takes an episode
            raise ValueError(f"mix: {protocol}={mix[protocol]:g} needs {max(budget, 1)} steps, but only "
                             f"the usable {protocol} episodes hold {available}")
        chosen = select_steps(component, budget, rng)
        component_train, component_heldout = split_heldout(chosen, holdout, rng)
        train += component_train
        heldout += component_heldout
        steps_by_protocol[protocol] = sum(e.num_steps for e in chosen)
    return DatasetPlan(
        train=tuple(sorted(e.id for e in train)),
        heldout=tuple(sorted(e.id for e in heldout)),
        steps_by_protocol=steps_by_protocol,
        train_steps=sum(e.num_steps for e in train),
        heldout_steps=sum(e.num_steps for e in heldout),
    )
