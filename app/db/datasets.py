"""Datasets in the store: draw one from the episodes (vbt_core.data.mixing does the choosing),
keep it as a named version with its split, and read its success labels back.

A label source maps episode ids to success labels; rewards are computed from them when the
dataset is loaded, never stored, so one set of episodes can be trained under any source.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping, Sequence

from sqlalchemy import func, select
from sqlalchemy.orm import InstrumentedAttribute, Session

from app.db.models import SPLITS, SYSTEM_ACCOUNTS, Dataset, DatasetEpisode, Episode, User
from app.db.queries import next_dataset_version
from app.db.success_models import predictions
from app.db.votes import majority_labels
from vbt_core.data.mixing import EpisodeSummary, plan_dataset

NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$")
USABLE_STATUSES = ("complete",)
# The paper's Success and VBT episodes "always terminate in success": a dataset takes theirs
# only when labelled success (under its label source) and conforming to their protocol.
SUCCESSES_ONLY = ("success", "vbt")


def _column_labels(column: InstrumentedAttribute) -> Callable[[Session, Sequence[int]], dict[int, bool]]:
    def labels(session: Session, episode_ids: Sequence[int]) -> dict[int, bool]:
        rows = session.execute(select(Episode.id, column)
                               .where(Episode.id.in_(list(episode_ids)), column.is_not(None)))
        return {episode_id: bool(label) for episode_id, label in rows}
    return labels


# "majority": the labelers' three votes; undecided episodes have no label, so are not usable.
def triaged_labels(session: Session, episode_ids: Sequence[int]) -> dict[int, bool]:
    """The majority where three votes decided, else the newest success model's prediction
    (P > 0.5): labels for every episode the model has seen, votes spent only where it was
    unsure (the labeling queue's order). Episodes saved after the model have none until voted."""
    labels = {episode_id: p > 0.5 for episode_id, p in predictions(session, episode_ids).items()}
    return {**labels, **majority_labels(session, episode_ids)}


LABELERS: dict[str, Callable[[Session, Sequence[int]], dict[int, bool]]] = {
    "simulator": _column_labels(Episode.success),
    "operator": _column_labels(Episode.operator_success),
    "majority": majority_labels,
    "triaged": triaged_labels,
}


def episode_labels(session: Session, episode_ids: Sequence[int], source: str) -> dict[int, bool]:
    """{episode id: success} under `source`; episodes without a label are left out."""
    if source not in LABELERS:
        raise ValueError(f"label_source: expected one of {', '.join(LABELERS)}, got {source!r}")
    return LABELERS[source](session, episode_ids)


def usable_summaries(session: Session, protocols: Sequence[str], label_source: str,
                     operator: str | None = None) -> list[EpisodeSummary]:
    """Complete episodes of `protocols` (recorded by `operator`, if named) that have a label
    under `label_source`; of the SUCCESSES_ONLY protocols, only conforming ones labelled success.
    Never one in the trash."""
    query = (select(Episode.id, Episode.protocol, Episode.num_steps, Episode.conforms)
             .where(Episode.protocol.in_(list(protocols)), Episode.status.in_(USABLE_STATUSES),
                    Episode.num_steps > 0, Episode.trashed_at.is_(None)))
    if operator is not None:
        query = query.join(User, User.id == Episode.operator_id).where(
            User.name == operator, User.system.is_(operator in SYSTEM_ACCOUNTS))
    rows = session.execute(query).all()
    labels = episode_labels(session, [r.id for r in rows], label_source)
    return [EpisodeSummary(r.id, r.protocol, r.num_steps) for r in rows if r.id in labels
            and (r.protocol not in SUCCESSES_ONLY or (labels[r.id] and r.conforms))]


def preview_dataset(session: Session, mix: Mapping[str, float], steps: int, holdout: float = 0.0, seed: int = 0,
                    label_source: str = "simulator", operator: str | None = None) -> dict:
    """What create_dataset would draw for this request, and, per protocol of the mix, what the
    store holds toward it (complete episodes, how many have a label under `label_source`, how
    many of those are usable, their steps, and the steps still missing); nothing is added."""
    if label_source not in LABELERS:
        raise ValueError(f"label_source: expected one of {', '.join(LABELERS)}, got {label_source!r}")
    usable = usable_summaries(session, list(mix), label_source, operator)
    complete = dict(session.execute(
        select(Episode.protocol, func.count()).where(Episode.protocol.in_(list(mix)), Episode.status.in_(USABLE_STATUSES),
                                                     Episode.num_steps > 0, Episode.trashed_at.is_(None))
        .group_by(Episode.protocol)).all())
    ids = list(session.scalars(select(Episode.id).where(Episode.protocol.in_(list(mix)),
                                                        Episode.status.in_(USABLE_STATUSES), Episode.trashed_at.is_(None))))
    labelled = episode_labels(session, ids, label_source)
    protocol_of = dict(session.execute(select(Episode.id, Episode.protocol).where(Episode.id.in_(ids))).all())
    rows = []
    for protocol, share in sorted(mix.items()):
        mine = [e for e in usable if e.protocol == protocol]
        need, have = round(share * steps), sum(e.num_steps for e in mine)
        rows.append({"protocol": protocol, "share": share, "complete_episodes": complete.get(protocol, 0),
                     "labelled_episodes": sum(protocol_of[i] == protocol for i in labelled),
                     "usable_episodes": len(mine), "usable_steps": have, "needed_steps": need,
                     "missing_steps": max(0, need - have)})
    try:
        plan = plan_dataset(usable, dict(mix), steps, holdout, seed)
        draw, problem = {"train_episodes": len(plan.train), "heldout_episodes": len(plan.heldout),
                         "train_steps": plan.train_steps, "heldout_steps": plan.heldout_steps,
                         "steps_by_protocol": plan.steps_by_protocol}, None
    except ValueError as error:
        draw, problem = None, str(error)
    return {"protocols": rows, "draw": draw, "problem": problem}


def failure_count(session: Session, dataset: Dataset) -> int:
    """How many of the dataset's episodes its label source calls failures."""
    ids = [m.episode_id for m in dataset.members]
    return sum(not label for label in episode_labels(session, ids, dataset.label_source).values())


def create_dataset(session: Session, name: str, mix: Mapping[str, float], steps: int,
                   holdout: float = 0.0, seed: int = 0, label_source: str = "simulator",
                   operator: str | None = None) -> Dataset:
    """Draw and add (not commit) the next version of dataset `name`, from `operator`'s
    episodes only if one is named. ValueError naming the field if the request is bad or
    cannot be met; nothing is added then."""
    if not NAME_PATTERN.match(name or ""):
        raise ValueError(f"name: expected 1..128 of letters, digits, '_', '.', '-' "
                         f"(starting with a letter or digit), got {name!r}")
    if label_source not in LABELERS:
        raise ValueError(f"label_source: expected one of {', '.join(LABELERS)}, got {label_source!r}")
    try:
        plan = plan_dataset(usable_summaries(session, list(mix), label_source, operator), dict(mix), steps,
                            holdout, seed)
    except ValueError as error:  # say what "usable" means here for a component short of steps
        if not str(error).startswith("mix:"):
            raise
        raise ValueError(f"{error} (usable: complete, with a {label_source} label; of "
                         f"{' and '.join(SUCCESSES_ONLY)}, only conforming successes)") from None
    members = [*plan.train, *plan.heldout]
    labels = episode_labels(session, members, label_source)
    spec = {"mix": dict(mix), "steps": steps, "holdout": holdout, "seed": seed, "operator": operator,
            "success_share": sum(labels[i] for i in members) / len(members),
            "train_episodes": len(plan.train), "heldout_episodes": len(plan.heldout),
            "train_steps": plan.train_steps, "heldout_steps": plan.heldout_steps,
            "steps_by_protocol": plan.steps_by_protocol}
    dataset = Dataset(name=name, version=next_dataset_version(session, name),
                      label_source=label_source, spec=spec)
    dataset.members = ([DatasetEpisode(episode_id=i, split="train") for i in plan.train]
                       + [DatasetEpisode(episode_id=i, split="heldout") for i in plan.heldout])
    session.add(dataset)
    session.flush()
    return dataset


def dataset_members(session: Session, dataset: Dataset, split: str | None = None) -> list[dict]:
    """The dataset's episodes (or one split's), train first then held out, each by id: its id,
    protocol, steps, split and label under the dataset's label source (None: none there)."""
    query = (select(Episode.id, Episode.protocol, Episode.num_steps, DatasetEpisode.split)
             .join(DatasetEpisode, DatasetEpisode.episode_id == Episode.id)
             .where(DatasetEpisode.dataset_id == dataset.id))
    if split is not None:
        query = query.where(DatasetEpisode.split == split)
    rows = sorted(session.execute(query), key=lambda r: (SPLITS.index(r.split), r.id))
    labels = episode_labels(session, [r.id for r in rows], dataset.label_source)
    return [{"id": r.id, "protocol": r.protocol, "num_steps": r.num_steps, "split": r.split,
             "label": labels.get(r.id)} for r in rows]
