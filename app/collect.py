"""Scripted collection into the store: one protocol episode per scene seed, every step
written as it happens (a crash loses at most the step in flight)."""

from __future__ import annotations

from typing import Callable, Iterator

from sqlalchemy.orm import Session, sessionmaker

from app.db.recorder import EpisodeRecorder
from vbt_core.protocols.rollout import EpisodeResult, run_episode
from vbt_core.protocols.scripted import ScriptedOperator
from vbt_core.sim import Action, ShirtGraspEnv

SCRIPTED_OPERATOR = "scripted"


def record_episode(sessions: sessionmaker[Session], env: ShirtGraspEnv, protocol: str, seed: int,
                   actions: Callable[[ShirtGraspEnv], Iterator[Action]],
                   operator: str = SCRIPTED_OPERATOR) -> tuple[int, EpisodeResult]:
    """Play and store one episode; returns its id and what happened."""
    recorder = EpisodeRecorder(sessions)

    def on_start(obs: dict) -> None:
        recorder.start(protocol, operator, seed, env.config.to_dict(), obs)

    def on_step(action, obs, reward, terminated, truncated, info, phase, new_events) -> None:
        recorder.record_step(action.to_dict(), reward, terminated, truncated, obs, info, phase,
                             env.get_state().physics, [(e.step, e.kind) for e in new_events])

    result = run_episode(env, protocol, seed, actions, on_start=on_start, on_step=on_step)
    episode_id = recorder.episode_id
    recorder.finish("complete", success=result.success, lift_fraction=result.lift_fraction,
                    operator_success=result.success)
    return episode_id, result


def collect_scripted(sessions: sessionmaker[Session], env: ShirtGraspEnv, protocol: str,
                     seeds: range) -> Iterator[tuple[int, EpisodeResult]]:
    """Record one scripted episode per seed (scene seed and operator seed alike)."""
    for seed in seeds:
        operator = ScriptedOperator(seed)
        yield record_episode(sessions, env, protocol, seed, lambda e, op=operator: op.actions(protocol, e))
