"""Reads and small writes over the store, shared by the recorder, the CLI and (later) the API."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from sqlalchemy import Select, exists, func, select
from sqlalchemy.dialects.postgresql import insert as postgresql_insert
from sqlalchemy.dialects.sqlite import insert as sqlite_insert
from sqlalchemy.orm import Session, selectinload

from app.db.models import (ROLES, SYSTEM_ACCOUNTS, Dataset, DatasetEpisode, Episode, EpisodeFlag, Frame,
                           KeyEvent, Step, User, Vote, utcnow)
from app.db.votes import decided_episodes


def get_or_create_user(session: Session, name: str, role: str = "operator") -> User:
    """The user called `name`; created with `role` if there is none yet (a name of
    SYSTEM_ACCOUNTS as the system's own account)."""
    if not name or len(name) > 64:
        raise ValueError(f"operator: expected a name of 1..64 characters, got {name!r}")
    if role not in ROLES:
        raise ValueError(f"role: expected one of {', '.join(ROLES)}, got {role!r}")
    system = name in SYSTEM_ACCOUNTS
    user = session.scalar(select(User).where(User.name == name))
    if user is None:
        # Processes can race to create one account (two evaluation helpers recording their
        # first rollouts at once): the second insert waits for the first and does nothing.
        insert = {"sqlite": sqlite_insert, "postgresql": postgresql_insert}[session.get_bind().dialect.name]
        session.execute(insert(User).values(name=name, role=role, system=system)
                        .on_conflict_do_nothing(index_elements=[User.name]))
        user = session.scalar(select(User).where(User.name == name))
    if system and not user.system:
        raise ValueError(f"operator: {name!r} is a person's account here, not the system's; rename that user")
    return user


def list_users(session: Session) -> list[User]:
    return list(session.scalars(select(User).order_by(User.id)))


def get_user(session: Session, name: str) -> User | None:
    return session.scalar(select(User).where(User.name == name))


def operator_day(session: Session, operator: str) -> tuple[int, int]:
    """(complete episodes `operator` saved since midnight UTC, how many of them conform): the
    cockpit tells an operator where they stand after each save."""
    midnight = utcnow().replace(hour=0, minute=0, second=0, microsecond=0)
    saved, conforming = session.execute(
        select(func.count(Episode.id), func.count(Episode.id).filter(Episode.conforms.is_(True)))
        .join(User, User.id == Episode.operator_id)
        .where(User.name == operator, Episode.status == "complete", Episode.ended_at >= midnight)).one()
    return saved, conforming


def resumable_episode_ids(session: Session, operator_id: int) -> list[int]:
    """The operator's `incomplete` episodes, which the cockpit can pick up again."""
    return list(session.scalars(select(Episode.id).where(
        Episode.operator_id == operator_id, Episode.status == "incomplete").order_by(Episode.id)))


@dataclass(frozen=True)
class EpisodeFilter:
    """What the episode lists can be narrowed to (None: any)."""

    protocol: str | None = None
    statuses: Sequence[str] | None = None
    trashed: bool | None = False  # False: out of the trash, True: in it, None: both
    operator_id: int | None = None
    key_event: str | None = None  # holds at least one key event of this kind
    dataset_id: int | None = None  # a member of this dataset version
    success: bool | None = None  # the simulator's verdict
    label: str | None = None  # the labelers' majority: "success", "failure" or "undecided"
    flag: str | None = None  # raising this quality flag, not dismissed (app/db/flags.py)


def _filtered(query: Select, where: EpisodeFilter) -> Select:
    if where.protocol is not None:
        query = query.where(Episode.protocol == where.protocol)
    if where.statuses is not None:
        query = query.where(Episode.status.in_(list(where.statuses)))
    if where.trashed is not None:
        query = query.where(Episode.trashed_at.is_not(None) if where.trashed else Episode.trashed_at.is_(None))
    if where.operator_id is not None:
        query = query.where(Episode.operator_id == where.operator_id)
    if where.key_event is not None:
        query = query.where(exists().where(KeyEvent.episode_id == Episode.id, KeyEvent.kind == where.key_event))
    if where.dataset_id is not None:
        query = query.where(exists().where(DatasetEpisode.episode_id == Episode.id,
                                           DatasetEpisode.dataset_id == where.dataset_id))
    if where.success is not None:
        query = query.where(Episode.success.is_(where.success))
    if where.flag is not None:
        query = query.where(exists().where(EpisodeFlag.episode_id == Episode.id, EpisodeFlag.name == where.flag,
                                           EpisodeFlag.dismissed_at.is_(None)))
    if where.label is not None:
        if where.label == "undecided":
            query = query.where(Episode.id.not_in(decided_episodes().with_only_columns(Vote.episode_id)))
        else:
            decided = decided_episodes(where.label == "success").with_only_columns(Vote.episode_id)
            query = query.where(Episode.id.in_(decided))
    return query


def list_episodes(session: Session, protocol: str | None = None, statuses: Sequence[str] | None = None,
                  trashed: bool | None = False, where: EpisodeFilter | None = None,
                  limit: int | None = None, offset: int = 0, newest_first: bool = False) -> list[Episode]:
    """Episodes by id (oldest first unless `newest_first`), with operator and key events
    loaded, narrowed by `where` (or by protocol, statuses and trash alone), a page of
    `limit` from `offset` if given."""
    where = where or EpisodeFilter(protocol, statuses, trashed)
    query = (_filtered(select(Episode), where).options(selectinload(Episode.key_events), selectinload(Episode.flags))
             .order_by(Episode.id.desc() if newest_first else Episode.id).offset(offset).limit(limit))
    return list(session.scalars(query))


def count_episodes(session: Session, where: EpisodeFilter) -> int:
    return session.scalar(_filtered(select(func.count(Episode.id)), where))


def episode_steps(session: Session, episode_id: int) -> list[dict]:
    """Each step of an episode as the episode browser shows it: the action, the reward and
    phase stored with it, and the lift fraction and gripper state after it."""
    rows = session.execute(
        select(Step.index, Step.dx, Step.dy, Step.dz, Step.gripper, Step.terminate, Step.reward, Step.phase,
               Step.terminal, Step.info, Frame.gripper_closed)
        .join(Frame, (Frame.episode_id == Step.episode_id) & (Frame.index == Step.index + 1))
        .where(Step.episode_id == episode_id).order_by(Step.index)).all()
    return [{"index": r.index, "action": {"dx": r.dx, "dy": r.dy, "dz": r.dz, "gripper": r.gripper,
                                          "terminate": r.terminate},
             "reward": r.reward, "phase": r.phase, "terminal": r.terminal,
             "lift_fraction": float((r.info or {}).get("lift_fraction", 0.0)), "gripper_closed": r.gripper_closed}
            for r in rows]


def next_dataset_version(session: Session, name: str) -> int:
    latest = session.scalar(select(func.max(Dataset.version)).where(Dataset.name == name))
    return (latest or 0) + 1


def get_dataset(session: Session, name: str, version: int | None = None) -> Dataset:
    """Dataset `name` at `version` (default: the latest); LookupError if there is none."""
    query = select(Dataset).where(Dataset.name == name)
    query = query.where(Dataset.version == version) if version is not None else query
    dataset = session.scalar(query.order_by(Dataset.version.desc()).limit(1))
    if dataset is None:
        wanted = f"{name!r}" + (f" version {version}" if version is not None else "")
        raise LookupError(f"dataset: no dataset {wanted}")
    return dataset


def dataset_episode_ids(session: Session, dataset_id: int, split: str | None = None) -> list[int]:
    query = select(DatasetEpisode.episode_id).where(DatasetEpisode.dataset_id == dataset_id)
    if split is not None:
        query = query.where(DatasetEpisode.split == split)
    return list(session.scalars(query.order_by(DatasetEpisode.episode_id)))


def dataset_split_episodes(session: Session, dataset_id: int, split: str | None = None) -> list:
    """(id, protocol, num_steps, success, split) rows of a dataset's episodes, by id."""
    query = (select(Episode.id, Episode.protocol, Episode.num_steps, Episode.success, DatasetEpisode.split)
             .join(DatasetEpisode, DatasetEpisode.episode_id == Episode.id)
             .where(DatasetEpisode.dataset_id == dataset_id).order_by(Episode.id))
    if split is not None:
        query = query.where(DatasetEpisode.split == split)
    return list(session.execute(query).all())


def list_datasets(session: Session) -> list[Dataset]:
    return list(session.scalars(select(Dataset).order_by(Dataset.name, Dataset.version)))


def frame_png(session: Session, episode_id: int, index: int, camera: str) -> bytes | None:
    """The stored PNG of observation `index` of an episode, from `camera` ("wrist" or "overhead")."""
    return session.scalar(select(getattr(Frame, camera))
                          .where(Frame.episode_id == episode_id, Frame.index == index))
