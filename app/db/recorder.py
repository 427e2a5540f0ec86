"""EpisodeRecorder: the episode runner's sink, one small transaction per step.

Each `record` commits step i, frame i + 1 and the episode's step count together, so a crash
(kill -9 included) loses at most the step in flight and never leaves a step without its
frame. An A/B rollout, which is played again from its index alone if its worker dies, is
recorded `buffered`: its steps are held and written with its end, in one transaction, so the
batch's simulators do not queue for the store's write lock at every step. Every step is
checked against the contract (vbt_core.contract) of the episode's simulator config first, so
nothing malformed is stored; frames are encoded before the transaction opens, keeping write
locks short.

    rec = EpisodeRecorder(session_factory, operator="scripted")
    result = EpisodeRunner(env, sink=rec).run("vbt", seed, source)
    rec.complete(result, operator_success=result.success)
"""

from __future__ import annotations

import secrets
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from sqlalchemy import and_, bindparam, select, update
from sqlalchemy.orm import Session, sessionmaker

from app.db.flags import flag_saved
from app.db.interrupted import mark_interrupted
from app.db.models import FINISHED_STATUSES, PROTOCOLS, Episode, Frame, KeyEvent, Step, utcnow
from app.db.queries import get_or_create_user
from app.db.stored_steps import past_steps
from vbt_core.contract import EnvSpec
from vbt_core.data.codec import decode_physics, encode_physics, encode_png
from vbt_core.protocols.runner import EpisodeResult, PastStep, StepRecord

__all__ = ["EpisodeRecorder", "frame_row", "mark_interrupted"]

HEARTBEAT_S = 10.0  # a buffered episode's heartbeat, well inside VBT_RECORDING_TIMEOUT_S (120 s)

# A step's write in Core statements built once: the ORM's bulk insert and a WHERE clause built
# afresh every step cost 1.4 ms of CPU a step against 0.6 (2026-12-23), in the cockpit's
# per-keypress path and every collection step.
_INSERT = {table: table.__table__.insert() for table in (Step, Frame, KeyEvent)}
_EPISODES = Episode.__table__
# The episode, while it is recording and this recorder writes it (parameters: `_whose`).
_MINE = and_(_EPISODES.c.id == bindparam("b_episode"), _EPISODES.c.status == "recording",
             _EPISODES.c.recorder == bindparam("b_token"))
_BEAT = _EPISODES.update().where(_MINE).values(heartbeat_at=bindparam("b_now"))
_ADVANCE = _BEAT.values(num_steps=bindparam("b_steps"))


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.ndarray, np.generic)):
        return value.tolist()
    return value


@dataclass(frozen=True)
class ResumedEpisode:
    protocol: str
    seed: int
    steps: list[PastStep]
    physics: np.ndarray | None  # after the last step
    sim_config: dict  # the simulator it was recorded in


def frame_row(episode_id: int, index: int, obs: Mapping[str, Any]) -> dict[str, Any]:
    """The `frames` row for one observation (checked against the contract by the caller)."""
    ee = np.asarray(obs["ee_pos"], dtype=np.float64).reshape(-1)
    return {"episode_id": episode_id, "index": index,
            "wrist": encode_png(np.asarray(obs["wrist"])),
            "overhead": encode_png(np.asarray(obs["overhead"])),
            "ee_x": float(ee[0]), "ee_y": float(ee[1]), "ee_z": float(ee[2]),
            "gripper_closed": bool(int(obs["gripper_closed"]))}


class EpisodeRecorder:
    """Records one episode at a time of `operator` (a user name; a user with role operator
    is created if there is none) into the store behind `session_factory`; `miss_mode` is
    stored with each episode it starts (the scripted VBT operator's, else None)."""

    def __init__(self, session_factory: sessionmaker[Session], operator: str, miss_mode: str | None = None,
                 buffered: bool = False):
        self._sessions = session_factory
        self.buffered = buffered
        self._held = self._no_rows()  # a buffered episode's rows, until its end is committed
        self._beat_at = 0.0  # when a buffered episode last told the sweep its writer is alive
        self.operator = operator
        self.miss_mode = miss_mode
        self.episode_id: int | None = None
        self.num_steps = 0
        self._ended = False
        self._spec: EnvSpec | None = None
        self._token: str | None = None  # this recorder's mark on the episode it writes

    def start(self, protocol: str, seed: int, sim_config: dict, observation: Mapping[str, Any]) -> int:
        """Create the episode (status `recording`) with frame 0; return its id."""
        if self.episode_id is not None:
            raise RuntimeError(f"start: episode {self.episode_id} is still recording; finish() it first")
        if protocol not in PROTOCOLS:
            raise ValueError(f"protocol: expected one of {', '.join(PROTOCOLS)}, got {protocol!r}")
        spec = EnvSpec.of(sim_config)
        spec.check_observation(observation)
        frame, token = frame_row(0, 0, observation), secrets.token_hex(8)
        with self._sessions.begin() as session:
            user = get_or_create_user(session, self.operator)
            episode = Episode(protocol=protocol, operator_id=user.id, seed=int(seed),
                              sim_config=_jsonable(dict(sim_config)), status="recording",
                              num_steps=0, heartbeat_at=utcnow(), recorder=token,
                              miss_mode=self.miss_mode)
            session.add(episode)
            session.flush()
            frame["episode_id"] = episode.id
            session.connection().execute(_INSERT[Frame], frame)
        self.episode_id, self.num_steps, self._ended, self._spec = episode.id, 0, False, spec
        self._token, self._held, self._beat_at = token, self._no_rows(), time.monotonic()
        return episode.id

    def record(self, step: StepRecord) -> None:
        """Store step i (the executed action, what it earned, the physics state after it),
        frame i + 1 (the observation after the action) and the key events this step settled,
        in one transaction."""
        episode_id = self._recording("record")
        if self._ended:
            raise RuntimeError(f"record: episode {episode_id} already terminated or truncated")
        index = self.num_steps
        if step.index != index:
            raise ValueError(f"step.index: expected {index} (the next step), got {step.index}")
        action = self._spec.check_action(step.action)
        self._spec.check_observation(step.observation)
        events = [self._key_event_row(episode_id, e.step, e.kind, last=index) for e in step.key_events]
        frame = frame_row(episode_id, index + 1, step.observation)
        row = {"episode_id": episode_id, "index": index, **action.to_dict(),
               "reward": float(step.reward), "terminal": bool(step.terminated),
               "truncated": bool(step.truncated), "phase": str(step.phase),
               "physics": encode_physics(step.physics), "info": _jsonable(dict(step.info))}
        stored = not self.buffered  # a buffered step is held, and only beats now and then
        if stored or time.monotonic() - self._beat_at > HEARTBEAT_S:
            with self._sessions.begin() as session:
                connection = session.connection()
                if stored:
                    connection.execute(_INSERT[Step], row)
                    connection.execute(_INSERT[Frame], frame)
                    if events:
                        connection.execute(_INSERT[KeyEvent], events)
                mine = {**self._whose(episode_id), "b_now": utcnow()}
                live = (connection.execute(_ADVANCE, {**mine, "b_steps": index + 1}) if stored else
                        connection.execute(_BEAT, mine)).rowcount
                if live != 1:
                    session.rollback()  # store nothing past the sweep
                    self._swept(episode_id, "record")
            self._beat_at = time.monotonic()
        if not stored:
            for table, rows in ((Step, [row]), (Frame, [frame]), (KeyEvent, events)):
                self._held[table] += rows
        self.num_steps = index + 1
        self._ended = step.ended

    @staticmethod
    def _key_event_row(episode_id: int, step: int, kind: str, last: int) -> dict[str, Any]:
        if not 0 <= step <= last:
            raise ValueError(f"key_event.step: expected 0..{last}, got {step}")
        if not kind or len(kind) > 32:
            raise ValueError(f"key_event.kind: expected a name of 1..32 characters, got {kind!r}")
        return {"episode_id": episode_id, "step": int(step), "kind": kind}

    def complete(self, result: EpisodeResult, operator_success: bool | None = None) -> None:
        """End the episode the runner played as `complete`, with the simulator's verdict and
        the protocol's on whether it conformed."""
        self.finish("complete", success=result.success, lift_fraction=result.lift_fraction,
                    operator_success=operator_success, conforms=result.conforms)

    def finish(self, status: str = "complete", success: bool | None = None,
               lift_fraction: float | None = None, operator_success: bool | None = None,
               conforms: bool | None = None) -> None:
        """End the episode as `complete` or `discarded` (kept, never used for datasets)."""
        episode_id = self._recording("finish")
        if status not in FINISHED_STATUSES:
            raise ValueError(f"status: expected one of {', '.join(FINISHED_STATUSES)}, got {status!r}")
        if status == "complete" and (self.num_steps == 0 or success is None or lift_fraction is None):
            raise ValueError("finish: a complete episode needs at least one step, success and lift_fraction")
        if not self._end(episode_id, status=status, success=None if success is None else bool(success),
                         lift_fraction=None if lift_fraction is None else float(lift_fraction),
                         operator_success=None if operator_success is None else bool(operator_success),
                         conforms=None if conforms is None else bool(conforms)):
            self._swept(episode_id, "finish")
        self.episode_id = None
        if status == "complete":
            flag_saved(self._sessions, episode_id)

    def interrupt(self) -> None:
        """The writer goes away mid-episode (a closed tab): keep the episode as `incomplete`
        (a swept one is already; one resumed elsewhere since is left alone)."""
        self._end(self._recording("interrupt"), status="incomplete")
        self.episode_id = None

    @staticmethod
    def _no_rows() -> dict[type, list[dict]]:
        return {Step: [], Frame: [], KeyEvent: []}

    def _end(self, episode_id: int, **values: Any) -> bool:
        """Close the episode with `values` and write its held rows, in one transaction; False
        if it is no longer this recorder's. The held rows are kept until that commits, so a
        failed commit can be tried again. Each table's rows come from one builder, so all have
        the same keys (Core compiles an executemany from the first row's)."""
        with self._sessions.begin() as session:
            connection = session.connection()
            ended = connection.execute(_EPISODES.update().where(_MINE).values(
                num_steps=self.num_steps, ended_at=utcnow(), recorder=None, **values),
                self._whose(episode_id)).rowcount == 1
            for table, rows in self._held.items():
                if ended and rows:
                    connection.execute(_INSERT[table], rows)
        self._held = self._no_rows()  # written, or not ours to write any more
        return ended

    def _whose(self, episode_id: int) -> dict[str, Any]:
        """`_MINE`'s parameters for this recorder's episode."""
        return {"b_episode": episode_id, "b_token": self._token}

    def _swept(self, episode_id: int, what: str) -> None:
        """The sweep took the episode while this writer stalled (and another tab may have
        resumed it since): this writer lets go of it, writing nothing, and says so."""
        self.episode_id = None
        raise RuntimeError(f"{what}: episode {episode_id} is no longer this tab's (marked incomplete after no "
                           "heartbeat); resume it to go on")

    def resume(self, episode_id: int) -> ResumedEpisode:
        """Take this operator's `incomplete` episode back to `recording`; return what it holds."""
        if self.episode_id is not None:
            raise RuntimeError(f"resume: episode {self.episode_id} is still recording; finish() it first")
        with self._sessions.begin() as session:
            episode = session.get(Episode, episode_id)
            if episode is None or episode.operator.name != self.operator:
                raise ValueError(f"episode {episode_id}: no such episode of {self.operator!r}")
            if episode.status != "incomplete":
                raise ValueError(f"episode {episode_id}: is {episode.status}; only incomplete ones resume")
            # Guarded: of two tabs resuming at once, only one's UPDATE still finds it incomplete.
            token = secrets.token_hex(8)
            taken = session.execute(update(Episode).where(Episode.id == episode_id, Episode.status == "incomplete")
                                    .values(status="recording", ended_at=None, heartbeat_at=utcnow(), recorder=token)
                                    .execution_options(synchronize_session=False)).rowcount
            if taken != 1:
                raise ValueError(f"episode {episode_id}: another tab resumed it first")
            steps = past_steps(session, episode_id)
            last = session.scalar(select(Step.physics).where(Step.episode_id == episode_id)
                                  .order_by(Step.index.desc()).limit(1))
            protocol, seed, config = episode.protocol, episode.seed, episode.sim_config
        self.episode_id, self.num_steps, self._ended, self._token = episode_id, len(steps), False, token
        self._spec = EnvSpec.of(config)
        return ResumedEpisode(protocol, seed, steps, None if last is None else decode_physics(last), config)

    def _recording(self, what: str) -> int:
        if self.episode_id is None:
            raise RuntimeError(f"{what}: no episode is recording; call start() first")
        return self.episode_id
