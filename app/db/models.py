"""Table models. Portable types only (Integer, BigInteger, String, Float, Boolean, JSON,
LargeBinary, DateTime) so the same schema runs on SQLite and PostgreSQL.

An episode of T steps has T rows in `steps` (action i, what it earned, the physics state
after it) and T + 1 rows in `frames` (observation 0..T: both cameras as PNG and the
proprioception), because a learner needs o_0..o_T; proprio lives with the frames for that
reason. Deleting an episode is explicit and cascades to its steps, frames and key events;
an episode that belongs to a dataset cannot be deleted (RESTRICT), so datasets never change
behind their users' backs.
"""

from __future__ import annotations

import secrets
from datetime import datetime, timezone
from typing import Any

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    CheckConstraint,
    DateTime,
    Float,
    ForeignKey,
    Integer,
    LargeBinary,
    MetaData,
    String,
    UniqueConstraint,
    func,
    select,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, column_property, mapped_column, relationship

from vbt_core.data.flags import FLAG_NAMES
from vbt_core.protocols import PROTOCOLS as PROTOCOL_CLASSES

ROLES = ("operator", "labeler", "researcher", "admin")
# The collection protocols, then "evaluation": a policy's rollout in an A/B evaluation.
PROTOCOLS = tuple(PROTOCOL_CLASSES)
EPISODE_STATUSES = ("recording", "complete", "discarded", "incomplete")
FINISHED_STATUSES = ("complete", "discarded")
LABEL_SOURCES = ("simulator", "operator", "majority", "triaged")
SPLITS = ("train", "heldout")
CAMERAS = ("wrist", "overhead")  # the image columns of `frames`

# Named constraints: Alembic (batch mode on SQLite included) can only drop what has a name.
NAMING_CONVENTION = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_N_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}


def utcnow() -> datetime:
    return datetime.now(timezone.utc)


def as_utc(moment: datetime) -> datetime:
    """SQLite hands back naive datetimes (stored as UTC), PostgreSQL aware ones: all leave aware, in UTC."""
    return moment.replace(tzinfo=timezone.utc) if moment.tzinfo is None else moment.astimezone(timezone.utc)


def one_of(column: str, values: tuple[str, ...]) -> str:
    return f"{column} IN ({', '.join(repr(v) for v in values)})"


class Base(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING_CONVENTION)
    type_annotation_map = {dict[str, Any]: JSON, datetime: DateTime(timezone=True)}


SYSTEM_ACCOUNTS = ("scripted", "evaluator")


class User(Base):
    __tablename__ = "users"
    __table_args__ = (CheckConstraint(one_of("role", ROLES), name="role"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(64), unique=True)
    role: Mapped[str] = mapped_column(String(16), default="operator")
    token_hash: Mapped[str | None] = mapped_column(String(255))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    # The product's own accounts (SYSTEM_ACCOUNTS: the scripted operator, the A/B evaluator),
    # marked here (migration 0008) rather than recognised by name; they have no token.
    system: Mapped[bool] = mapped_column(Boolean, default=False)

    @property
    def active(self) -> bool:
        """Whether a token logs this user in (revoking it disables the user)."""
        return self.token_hash is not None


class Episode(Base):
    __tablename__ = "episodes"
    __table_args__ = (CheckConstraint(one_of("status", EPISODE_STATUSES), name="status"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    protocol: Mapped[str] = mapped_column(String(32), index=True)
    operator_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="RESTRICT"), index=True)
    seed: Mapped[int] = mapped_column(BigInteger)
    sim_config: Mapped[dict[str, Any]]
    status: Mapped[str] = mapped_column(String(16), index=True, default="recording")
    # Simulator ground truth, and what the operator said (None: not asked).
    success: Mapped[bool | None] = mapped_column(Boolean)
    lift_fraction: Mapped[float | None] = mapped_column(Float)
    operator_success: Mapped[bool | None] = mapped_column(Boolean)
    # Whether the episode followed its protocol (the protocol's own judgement; None: not
    # judged, e.g. discarded or stored before episodes recorded it).
    conforms: Mapped[bool | None] = mapped_column(Boolean)
    num_steps: Mapped[int] = mapped_column(Integer, default=0)
    started_at: Mapped[datetime] = mapped_column(default=utcnow)
    ended_at: Mapped[datetime | None]
    # When the writer of a `recording` episode last showed it was alive (each step, and the
    # cockpit's heartbeat): app/db/interrupted.py sweeps the stale ones (migration 0012). The
    # writing recorder's random token: only it writes the episode's steps and its end.
    heartbeat_at: Mapped[datetime | None]
    recorder: Mapped[str | None] = mapped_column(String(128))
    # In the trash (migration 0011): out of the labeling queue and of new datasets, still on
    # disk until `vbt trash empty`; datasets built before keep it.
    trashed_at: Mapped[datetime | None]
    trash_reason: Mapped[str | None] = mapped_column(String(255))
    # How the scripted VBT operator missed on purpose (vbt_core.protocols.scripted.MISS_MODES;
    # migration 0014); None for every other episode, a person's included.
    miss_mode: Mapped[str | None] = mapped_column(String(16))
    # When its quality flags were last computed (migration 0015); None: not yet, which
    # `vbt flags backfill` does.
    flagged_at: Mapped[datetime | None]

    operator: Mapped[User] = relationship(lazy="joined")
    key_events: Mapped[list[KeyEvent]] = relationship(order_by="KeyEvent.step",
                                                      cascade="all, delete-orphan",
                                                      passive_deletes=True)
    flags: Mapped[list[EpisodeFlag]] = relationship(order_by="[EpisodeFlag.start_step, EpisodeFlag.id]",
                                                    cascade="all, delete-orphan", passive_deletes=True)


class EpisodeFlag(Base):
    """What in an episode is worth a look (vbt_core/data/flags.py), its steps and why; a
    reviewer keeps the episode (the flag dismissed, audited) or trashes it."""

    __tablename__ = "episode_flags"
    __table_args__ = (CheckConstraint(one_of("name", FLAG_NAMES), name="name"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    episode_id: Mapped[int] = mapped_column(ForeignKey("episodes.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(32), index=True)
    start_step: Mapped[int] = mapped_column(Integer)
    end_step: Mapped[int] = mapped_column(Integer)
    reason: Mapped[str] = mapped_column(String(255))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    dismissed_at: Mapped[datetime | None]
    dismissed_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))


class Step(Base):
    """Transition `index`: action a_i taken in observation i, leading to observation i + 1."""

    __tablename__ = "steps"

    episode_id: Mapped[int] = mapped_column(ForeignKey("episodes.id", ondelete="CASCADE"),
                                            primary_key=True)
    index: Mapped[int] = mapped_column(Integer, primary_key=True)
    dx: Mapped[float] = mapped_column(Float)
    dy: Mapped[float] = mapped_column(Float)
    dz: Mapped[float] = mapped_column(Float)
    gripper: Mapped[float] = mapped_column(Float)
    terminate: Mapped[float] = mapped_column(Float)
    reward: Mapped[float] = mapped_column(Float)
    terminal: Mapped[bool] = mapped_column(Boolean)
    truncated: Mapped[bool] = mapped_column(Boolean)
    phase: Mapped[str] = mapped_column(String(32))
    # zlib-compressed float64 physics state after the action (vbt_core.data.codec).
    physics: Mapped[bytes] = mapped_column(LargeBinary)
    info: Mapped[dict[str, Any]]


class Frame(Base):
    """Observation `index` (0..T): both cameras as PNG, and the proprioception."""

    __tablename__ = "frames"

    episode_id: Mapped[int] = mapped_column(ForeignKey("episodes.id", ondelete="CASCADE"),
                                            primary_key=True)
    index: Mapped[int] = mapped_column(Integer, primary_key=True)
    wrist: Mapped[bytes] = mapped_column(LargeBinary)
    overhead: Mapped[bytes] = mapped_column(LargeBinary)
    ee_x: Mapped[float] = mapped_column(Float)
    ee_y: Mapped[float] = mapped_column(Float)
    ee_z: Mapped[float] = mapped_column(Float)
    gripper_closed: Mapped[bool] = mapped_column(Boolean)


class KeyEvent(Base):
    __tablename__ = "key_events"
    __table_args__ = (UniqueConstraint("episode_id", "step", "kind"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    episode_id: Mapped[int] = mapped_column(ForeignKey("episodes.id", ondelete="CASCADE"), index=True)
    step: Mapped[int] = mapped_column(Integer)
    kind: Mapped[str] = mapped_column(String(32))


class Dataset(Base):
    """A named, versioned set of episodes; `spec` keeps how it was drawn (mix, steps,
    holdout, seed) and what came out, so it can be explained and redrawn."""

    __tablename__ = "datasets"
    __table_args__ = (UniqueConstraint("name", "version"),
                      CheckConstraint(one_of("label_source", LABEL_SOURCES), name="label_source"))

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(128))
    version: Mapped[int] = mapped_column(Integer)
    label_source: Mapped[str] = mapped_column(String(16))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    spec: Mapped[dict[str, Any]]

    members: Mapped[list[DatasetEpisode]] = relationship(cascade="all, delete-orphan",
                                                         passive_deletes=True)


class DatasetEpisode(Base):
    __tablename__ = "dataset_episodes"
    __table_args__ = (CheckConstraint(one_of("split", SPLITS), name="split"),)

    dataset_id: Mapped[int] = mapped_column(ForeignKey("datasets.id", ondelete="CASCADE"),
                                            primary_key=True)
    episode_id: Mapped[int] = mapped_column(ForeignKey("episodes.id", ondelete="RESTRICT"),
                                            primary_key=True, index=True)
    split: Mapped[str] = mapped_column(String(8))


# Labeling (migration 0002). Each queued episode has one label_requests row; a vote bumps its
# num_votes with an UPDATE guarded by `num_votes < 3` in the vote's own transaction, so that row
# is the lock that serialises voters on one episode (a row lock on PostgreSQL, the write lock on
# SQLite) and its new value is the vote's slot. UNIQUE (episode_id, slot) with slot in 1..3 is
# the backstop: no code path can store a fourth vote.
VOTES_PER_EPISODE = 3
# Why an episode is in the queue: recorded data, or (later) a policy's evaluation rollout.
LABEL_KINDS = ("collection", "evaluation")
VOTE_ACTIONS = ("cast", "changed", "withdrawn")


def new_label_key() -> str:
    """A queue item's random key; a reopened item gets a new one, so its earlier voters cannot
    tell it was contested."""
    return secrets.token_urlsafe(18)


class LabelRequest(Base):
    """An episode waiting for (or holding) its three votes. `key` names its frames in URLs
    shown to labelers, so those say nothing about the episode (not even its length);
    `round` counts admin reopens."""

    __tablename__ = "label_requests"
    __table_args__ = (CheckConstraint(one_of("kind", LABEL_KINDS), name="kind"),
                      CheckConstraint(f"num_votes BETWEEN 0 AND {VOTES_PER_EPISODE}", name="num_votes"))

    id: Mapped[int] = mapped_column(primary_key=True)
    episode_id: Mapped[int] = mapped_column(ForeignKey("episodes.id", ondelete="CASCADE"), unique=True)
    key: Mapped[str] = mapped_column(String(32), unique=True, default=new_label_key)
    kind: Mapped[str] = mapped_column(String(16), default="collection")
    num_votes: Mapped[int] = mapped_column(Integer, default=0)
    round: Mapped[int] = mapped_column(Integer, default=1)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow)
    decided_at: Mapped[datetime | None]


class LabelLease(Base):
    """A queue item served to a labeler: the only items they may see frames of or vote on, so
    a key passed on by someone else (or guessed) gets them nothing (migration 0009)."""

    __tablename__ = "label_leases"
    __table_args__ = (UniqueConstraint("request_id", "labeler_id"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    request_id: Mapped[int] = mapped_column(ForeignKey("label_requests.id", ondelete="CASCADE"))
    labeler_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    served_at: Mapped[datetime] = mapped_column(default=utcnow)


class Vote(Base):
    """A labeler's current vote on an episode's final frames."""

    __tablename__ = "votes"
    __table_args__ = (UniqueConstraint("episode_id", "labeler_id"), UniqueConstraint("episode_id", "slot"),
                      CheckConstraint(f"slot BETWEEN 1 AND {VOTES_PER_EPISODE}", name="slot"))

    id: Mapped[int] = mapped_column(primary_key=True)
    episode_id: Mapped[int] = mapped_column(ForeignKey("episodes.id", ondelete="CASCADE"))
    labeler_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="RESTRICT"), index=True)
    slot: Mapped[int] = mapped_column(Integer)
    success: Mapped[bool] = mapped_column(Boolean)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow)


class VoteEvent(Base):
    """The audit trail, only ever appended to: each vote cast, changed, or withdrawn by an
    admin's reopen (`actor_id` is who acted, `labeler_id` whose vote it is)."""

    __tablename__ = "vote_events"
    __table_args__ = (CheckConstraint(one_of("action", VOTE_ACTIONS), name="action"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    episode_id: Mapped[int] = mapped_column(ForeignKey("episodes.id", ondelete="CASCADE"), index=True)
    labeler_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="RESTRICT"))
    actor_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="RESTRICT"))
    action: Mapped[str] = mapped_column(String(16))
    success: Mapped[bool] = mapped_column(Boolean)
    round: Mapped[int] = mapped_column(Integer)
    reason: Mapped[str | None] = mapped_column(String(255))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


AUDIT_ACTIONS = ("user_created", "token_rotated", "token_revoked", "label_reopened", "job_cancelled",
                 "episode_trashed", "episode_restored", "trash_emptied", "flags_dismissed")


class AuditEvent(Base):
    """Who changed who may do what, or withdrew work, and when: only ever appended to, read by
    admins (migration 0010). `actor_id` None: the command line on the store's host."""

    __tablename__ = "audit_events"
    __table_args__ = (CheckConstraint(one_of("action", AUDIT_ACTIONS), name="action"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    actor_id: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="RESTRICT"))
    action: Mapped[str] = mapped_column(String(32), index=True)
    target: Mapped[str] = mapped_column(String(128))
    detail: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)

    actor: Mapped[User | None] = relationship(lazy="joined")


# Jobs (migration 0003). The worker claims a queued job (or a running one whose heartbeat
# expired) with one guarded UPDATE; `attempt` is bumped by each claim, and every later write
# of the claimant is guarded by (worker, attempt), so a worker that lost its job (cancelled,
# or re-claimed after a stall) can never overwrite its successor.
JOB_KINDS = ("train", "analyze", "evaluate", "reproduce", "success", "export")
JOB_STATUSES = ("queued", "running", "done", "failed", "cancelled")


class Job(Base):
    __tablename__ = "jobs"
    __table_args__ = (CheckConstraint(one_of("kind", JOB_KINDS), name="kind"),
                      CheckConstraint(one_of("status", JOB_STATUSES), name="status"))

    id: Mapped[int] = mapped_column(primary_key=True)
    kind: Mapped[str] = mapped_column(String(16))
    status: Mapped[str] = mapped_column(String(16), index=True, default="queued")
    params: Mapped[dict[str, Any]]
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    # Training: the logged metric records ({"step", losses...}); evaluation: counts.
    metrics: Mapped[list | None] = mapped_column(JSON)
    error: Mapped[str | None] = mapped_column(String(4000))
    worker: Mapped[str | None] = mapped_column(String(128))
    attempt: Mapped[int] = mapped_column(Integer, default=0)
    created_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    started_at: Mapped[datetime | None]
    heartbeat_at: Mapped[datetime | None]
    finished_at: Mapped[datetime | None]


class Worker(Base):
    """A live `vbt worker` (migration 0007): what it takes and when it last heartbeat, so that
    /api/health can say who is working and whether queued jobs have anyone to run them. A
    worker removes its row when it stops; one killed -9 leaves a row whose heartbeat ages."""

    __tablename__ = "workers"

    tag: Mapped[str] = mapped_column(String(128), primary_key=True)  # "host:pid", as jobs.worker
    kinds: Mapped[list] = mapped_column(JSON)
    started_at: Mapped[datetime] = mapped_column(default=utcnow)
    heartbeat_at: Mapped[datetime] = mapped_column(default=utcnow)
    job_id: Mapped[int | None] = mapped_column(Integer)  # the job it runs now


class Checkpoint(Base):
    """A trained model: the run directory it was trained in, the step it was saved at and the
    artifact (app/artifacts.py) any process loads it from; a train job's checkpoint is the one
    with its job_id."""

    __tablename__ = "checkpoints"
    __table_args__ = (UniqueConstraint("path", "step"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"), index=True)
    dataset: Mapped[str] = mapped_column(String(128))
    dataset_version: Mapped[int] = mapped_column(Integer)
    algo: Mapped[str] = mapped_column(String(8))
    preset: Mapped[str] = mapped_column(String(16))
    step: Mapped[int] = mapped_column(Integer)
    path: Mapped[str] = mapped_column(String(1024))
    # The key of its tar in the artifact store; None for rows made before the store (their
    # path is read instead, on the machine that trained them).
    artifact: Mapped[str | None] = mapped_column(String(256))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    # The TrainConfig it was trained with (TrainConfig.to_dict()); None for rows made before.
    config: Mapped[dict[str, Any] | None]

    @property
    def seed(self) -> int | None:
        return None if self.config is None else self.config["seed"]

    @property
    def beta(self) -> float | None:
        return None if self.config is None else self.config["beta"]


class SuccessModel(Base):
    """A success classifier a `success` job trained on decided majority labels
    (vbt_core/learn/success_model.py): its key in the artifact store and how it did on the labels it
    never saw (`metrics`). The newest orders the labeling queue and flags the majorities it
    confidently contradicts (migration 0016)."""

    __tablename__ = "success_models"

    id: Mapped[int] = mapped_column(primary_key=True)
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"), index=True)
    path: Mapped[str] = mapped_column(String(1024))
    trained_on: Mapped[int] = mapped_column(Integer)  # decided episodes, over every fold
    metrics: Mapped[dict[str, Any]]
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class SuccessPrediction(Base):
    """A success model's P(success) for one episode: out of fold for a decided episode (from
    the fold that left its label out), every model's mean for the others."""

    __tablename__ = "success_predictions"

    model_id: Mapped[int] = mapped_column(ForeignKey("success_models.id", ondelete="CASCADE"), primary_key=True)
    episode_id: Mapped[int] = mapped_column(ForeignKey("episodes.id", ondelete="CASCADE"), primary_key=True,
                                            index=True)
    p_success: Mapped[float] = mapped_column(Float)
    out_of_fold: Mapped[bool] = mapped_column(Boolean)


# A job's checkpoint, the newest it saved: a subquery of the job's own SELECT, so a list of
# jobs is one query.
Job.checkpoint_id = column_property(select(func.max(Checkpoint.id)).where(Checkpoint.job_id == Job.id)
                                    .correlate_except(Checkpoint).scalar_subquery())


class RolloutClaim(Base):
    """A worker playing rollout `index` of an evaluation job (migration 0013): any
    evaluate-worker claims the next free index, so N workers share one job; a claim older than
    the rollout timeout is free again (its worker died). Done rollouts are EvaluationEpisode rows."""

    __tablename__ = "rollout_claims"

    job_id: Mapped[int] = mapped_column(ForeignKey("jobs.id", ondelete="CASCADE"), primary_key=True)
    index: Mapped[int] = mapped_column(Integer, primary_key=True)
    worker: Mapped[str] = mapped_column(String(128))
    claimed_at: Mapped[datetime] = mapped_column(default=utcnow)


class EvaluationEpisode(Base):
    """Which policy ran an evaluation rollout. Only researchers' endpoints read this table:
    the episode itself (and so the labeling queue) says nothing about the policy."""

    __tablename__ = "evaluation_episodes"
    __table_args__ = (UniqueConstraint("job_id", "index"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    job_id: Mapped[int] = mapped_column(ForeignKey("jobs.id", ondelete="CASCADE"), index=True)
    index: Mapped[int] = mapped_column(Integer)
    episode_id: Mapped[int] = mapped_column(ForeignKey("episodes.id", ondelete="CASCADE"), unique=True)
    checkpoint_id: Mapped[int] = mapped_column(ForeignKey("checkpoints.id", ondelete="RESTRICT"), index=True)
    seed: Mapped[int] = mapped_column(BigInteger)
