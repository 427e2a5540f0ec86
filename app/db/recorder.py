"""EpisodeRecorder: what the collection loop calls, one small transaction per step.

Each `record_step` commits step i, frame i + 1 and the episode's step count together, so a
crash (kill -9 included) loses at most the step in flight and never leaves a step without
its frame. Frames are encoded before the transaction opens, keeping write locks short.

    rec = EpisodeRecorder(session_factory)
    episode_id = rec.start("vbt", "scripted", seed, sim_config, obs)
    rec.record_step(action, reward, terminated, truncated, obs, info, phase, physics_state)
    rec.key_event(step, "missed_grasp")
    rec.finish("complete", success=True, lift_fraction=0.93)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from sqlalchemy import insert, select, update
from sqlalchemy.orm import Session, sessionmaker

from app.db.interrupted import mark_interrupted, recorder_tag
from app.db.models import FINISHED_STATUSES, PROTOCOLS, Episode, Frame, KeyEvent, Step, utcnow
from app.db.queries import get_or_create_user
from vbt_core.data.codec import decode_physics, encode_physics, encode_png
from vbt_core.data.episode import ACTION_FIELDS
from vbt_core.sim.action import parse_action

__all__ = ["EpisodeRecorder", "frame_row", "mark_interrupted"]

OBS_KEYS = ("wrist", "overhead", "ee_pos", "gripper_closed")
DEFAULT_MAX_DELTA = 0.05


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.ndarray, np.generic)):
        return value.tolist()
    return value


@dataclass(frozen=True)
class StoredStep:
    action: dict[str, float]
    ee_pos: np.ndarray  # after the action
    info: dict[str, Any]


@dataclass(frozen=True)
class ResumedEpisode:
    protocol: str
    seed: int
    steps: list[StoredStep]
    physics: np.ndarray | None  # after the last step


def frame_row(episode_id: int, index: int, obs: Mapping[str, Any]) -> dict[str, Any]:
    """The `frames` row for one observation; ValueError naming a bad or missing key."""
    missing = [k for k in OBS_KEYS if k not in obs]
    if missing:
        raise ValueError(f"obs: missing keys {missing}; expected {list(OBS_KEYS)}")
    ee = np.asarray(obs["ee_pos"], dtype=np.float64).reshape(-1)
    if ee.shape != (3,):
        raise ValueError(f"obs.ee_pos: expected 3 values, got shape {np.shape(obs['ee_pos'])}")
    if int(obs["gripper_closed"]) not in (0, 1):
        raise ValueError(f"obs.gripper_closed: expected 0 or 1, got {obs['gripper_closed']!r}")
    return {"episode_id": episode_id, "index": index,
            "wrist": encode_png(np.asarray(obs["wrist"])),
            "overhead": encode_png(np.asarray(obs["overhead"])),
            "ee_x": float(ee[0]), "ee_y": float(ee[1]), "ee_z": float(ee[2]),
            "gripper_closed": bool(int(obs["gripper_closed"]))}


class EpisodeRecorder:
    """Records one episode at a time into the store behind `session_factory`."""

    def __init__(self, session_factory: sessionmaker[Session]):
        self._sessions = session_factory
        self.episode_id: int | None = None
        self.num_steps = 0
        self._ended = False
        self._max_delta = DEFAULT_MAX_DELTA

    def start(self, protocol: str, operator: str, seed: int, sim_config: dict,
              obs: Mapping[str, Any]) -> int:
        """Create the episode (status `recording`) with frame 0; return its id. The operator
        is a user name; a user with role operator is created if there is none."""
        if self.episode_id is not None:
            raise RuntimeError(f"start: episode {self.episode_id} is still recording; finish() it first")
        if protocol not in PROTOCOLS:
            raise ValueError(f"protocol: expected one of {', '.join(PROTOCOLS)}, got {protocol!r}")
        frame = frame_row(0, 0, obs)
        with self._sessions.begin() as session:
            user = get_or_create_user(session, operator)
            episode = Episode(protocol=protocol, operator_id=user.id, seed=int(seed),
                              sim_config=_jsonable(dict(sim_config)), status="recording",
                              num_steps=0, recorder=recorder_tag())
            session.add(episode)
            session.flush()
            frame["episode_id"] = episode.id
            session.execute(insert(Frame), [frame])
        self.episode_id, self.num_steps, self._ended = episode.id, 0, False
        self._max_delta = float(sim_config.get("max_delta", DEFAULT_MAX_DELTA))
        return episode.id

    def record_step(self, action: Mapping[str, Any], reward: float, terminated: bool,
                    truncated: bool, obs: Mapping[str, Any], info: Mapping[str, Any],
                    phase: str, physics_state: np.ndarray,
                    key_events: Sequence[tuple[int, str]] = ()) -> None:
        """Store step i (the action, what it earned, the physics state after it), frame i + 1
        (`obs`, the observation after the action) and the key events this step settled, as
        (step, kind) pairs, in one transaction."""
        episode_id = self._recording("record_step")
        if self._ended:
            raise RuntimeError(f"record_step: episode {episode_id} already terminated or truncated")
        act = parse_action(action)
        # Keep the displacement the env executed: it clips to +-max_delta.
        moves = {k: float(np.clip(getattr(act, k), -self._max_delta, self._max_delta))
                 for k in ("dx", "dy", "dz")}
        index = self.num_steps
        events = [self._key_event_row(episode_id, step, kind, last=index) for step, kind in key_events]
        frame = frame_row(episode_id, index + 1, obs)
        step = {"episode_id": episode_id, "index": index, **act.to_dict(), **moves,
                "reward": float(reward), "terminal": bool(terminated), "truncated": bool(truncated),
                "phase": str(phase), "physics": encode_physics(physics_state),
                "info": _jsonable(dict(info))}
        with self._sessions.begin() as session:
            session.execute(insert(Step), [step])
            session.execute(insert(Frame), [frame])
            if events:
                session.execute(insert(KeyEvent), events)
            session.execute(update(Episode).where(Episode.id == episode_id)
                            .values(num_steps=index + 1))
        self.num_steps = index + 1
        self._ended = bool(terminated or truncated)

    def key_event(self, step: int, kind: str) -> None:
        """A key event at step index `step`: a step already recorded or the one about to be."""
        episode_id = self._recording("key_event")
        row = self._key_event_row(episode_id, step, kind, last=self.num_steps)
        with self._sessions.begin() as session:
            session.execute(insert(KeyEvent), [row])

    @staticmethod
    def _key_event_row(episode_id: int, step: int, kind: str, last: int) -> dict[str, Any]:
        if not 0 <= step <= last:
            raise ValueError(f"key_event.step: expected 0..{last}, got {step}")
        if not kind or len(kind) > 32:
            raise ValueError(f"key_event.kind: expected a name of 1..32 characters, got {kind!r}")
        return {"episode_id": episode_id, "step": int(step), "kind": kind}

    def finish(self, status: str = "complete", success: bool | None = None,
               lift_fraction: float | None = None, operator_success: bool | None = None) -> None:
        """End the episode as `complete` or `discarded` (kept, never used for datasets)."""
        episode_id = self._recording("finish")
        if status not in FINISHED_STATUSES:
            raise ValueError(f"status: expected one of {', '.join(FINISHED_STATUSES)}, got {status!r}")
        if status == "complete" and (self.num_steps == 0 or success is None or lift_fraction is None):
            raise ValueError("finish: a complete episode needs at least one step, success and lift_fraction")
        with self._sessions.begin() as session:
            session.execute(update(Episode).where(Episode.id == episode_id).values(
                status=status, success=None if success is None else bool(success),
                lift_fraction=None if lift_fraction is None else float(lift_fraction),
                operator_success=None if operator_success is None else bool(operator_success),
                ended_at=utcnow(), recorder=None))
        self.episode_id = None

    def interrupt(self) -> None:
        """The writer goes away mid-episode (a closed tab): keep the episode as `incomplete`."""
        episode_id = self._recording("interrupt")
        with self._sessions.begin() as session:
            session.execute(update(Episode).where(Episode.id == episode_id).values(
                status="incomplete", ended_at=utcnow(), recorder=None))
        self.episode_id = None

    def resume(self, episode_id: int, operator: str) -> ResumedEpisode:
        """Take `operator`'s `incomplete` episode back to `recording`; return what it holds."""
        if self.episode_id is not None:
            raise RuntimeError(f"resume: episode {self.episode_id} is still recording; finish() it first")
        with self._sessions.begin() as session:
            episode = session.get(Episode, episode_id)
            if episode is None or episode.operator.name != operator:
                raise ValueError(f"episode {episode_id}: no such episode of {operator!r}")
            if episode.status != "incomplete":
                raise ValueError(f"episode {episode_id}: is {episode.status}; only incomplete ones resume")
            rows = session.execute(
                select(Step.dx, Step.dy, Step.dz, Step.gripper, Step.terminate, Step.info,
                       Frame.ee_x, Frame.ee_y, Frame.ee_z)
                .join(Frame, (Frame.episode_id == Step.episode_id) & (Frame.index == Step.index + 1))
                .where(Step.episode_id == episode_id).order_by(Step.index)).all()
            last = session.scalar(select(Step.physics).where(Step.episode_id == episode_id)
                                  .order_by(Step.index.desc()).limit(1))
            episode.status, episode.ended_at, episode.recorder = "recording", None, recorder_tag()
            protocol, seed, config = episode.protocol, episode.seed, episode.sim_config
        steps = [StoredStep(dict(zip(ACTION_FIELDS, row[:5])), np.array(row[6:9]), row[5]) for row in rows]
        self.episode_id, self.num_steps, self._ended = episode_id, len(steps), False
        self._max_delta = float(config.get("max_delta", DEFAULT_MAX_DELTA))
        return ResumedEpisode(protocol, seed, steps, None if last is None else decode_physics(last))

    def _recording(self, what: str) -> int:
        if self.episode_id is None:
            raise RuntimeError(f"{what}: no episode is recording; call start() first")
        return self.episode_id
