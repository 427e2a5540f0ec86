"""Scripted collection into the store: one protocol episode per scene seed, every step
written as it happens (a crash loses at most the step in flight)."""

from __future__ import annotations

from collections.abc import Iterator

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


def collect_scripted(sessions: sessionmaker[Session], env: ShirtGraspEnv, protocol: str, seeds: range,
                     miss_mix: dict[str, float] | None = None) -> Iterator[tuple[int, EpisodeResult]]:
    """Record one scripted episode per seed (scene seed and operator seed alike); a VBT
    episode's miss mode is drawn from `miss_mix` (default DEFAULT_MISS_MIX) and stored."""
    for seed in seeds:
        operator = ScriptedOperator(seed, miss_mix=miss_mix)
        miss_mode = operator.miss_mode if protocol == "vbt" else None
        yield record_episode(sessions, env, protocol, seed, operator.source(protocol, env), miss_mode=miss_mode)
