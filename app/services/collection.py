"""Scripted collection into the store: one protocol episode per scene seed, every step
written as it happens (a crash loses at most the step in flight).

Unless asked for given seeds (benches, tests), scene seeds are drawn at random from 2^31 and
stored with each episode, as a human's Random scene is: seeds 0, 1, 2, ... would let anyone
with the public simulator match a final frame to its first frames and tell a labeler that the
scripted operator made it."""

from __future__ import annotations

import secrets
from collections.abc import Iterable, Iterator

from sqlalchemy.orm import Session, sessionmaker

from app.db.recorder import EpisodeRecorder
from vbt_core.protocols.runner import ActionSource, EpisodeResult, EpisodeRunner
from vbt_core.protocols.scripted import ScriptedOperator
from vbt_core.sim import ShirtGraspEnv

SCRIPTED_OPERATOR = "scripted"


def record_episode(sessions: sessionmaker[Session], env: ShirtGraspEnv, protocol: str, seed: int,
                   source: ActionSource, operator: str = SCRIPTED_OPERATOR,
                   miss_mode: str | None = None) -> tuple[int, EpisodeResult]:
    """Play and store one episode; returns its id and what happened."""
    recorder = EpisodeRecorder(sessions, operator, miss_mode)
    result = EpisodeRunner(env, sink=recorder).run(protocol, seed, source)
    episode_id = recorder.episode_id
    recorder.complete(result, operator_success=result.success)
    return episode_id, result


def random_seeds(count: int) -> list[int]:
    """`count` distinct scene seeds drawn from 2^31 by the OS's generator."""
    seeds: set[int] = set()
    while len(seeds) < count:
        seeds.add(secrets.randbits(31))
    return sorted(seeds)


def collect_scripted(sessions: sessionmaker[Session], env: ShirtGraspEnv, protocol: str, seeds: Iterable[int],
                     miss_mix: dict[str, float] | None = None) -> Iterator[tuple[int, EpisodeResult]]:
    """Record one scripted episode per seed (scene seed and operator seed alike); a VBT
    episode's miss mode is drawn from `miss_mix` (default DEFAULT_MISS_MIX) and stored."""
    for seed in seeds:
        operator = ScriptedOperator(seed, miss_mix=miss_mix)
        miss_mode = operator.miss_mode if protocol == "vbt" else None
        yield record_episode(sessions, env, protocol, seed, operator.source(protocol, env), miss_mode=miss_mode)
