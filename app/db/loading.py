"""Episodes from the store into vbt_core.data arrays, and datasets into TransitionDatasets.

Reads go in chunks of episodes with plain column selects (no ORM objects, no physics blobs),
decoding each chunk's PNGs into one preallocated array. Decoding the PNGs (vbt_core/data/codec.py,
on several threads) is most of the time.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.db.datasets import episode_labels
from app.db.models import SPLITS, Episode, Frame, Step
from app.db.queries import dataset_episode_ids, get_dataset
from vbt_core.contract import EnvSpec
from vbt_core.data.codec import decode_pngs
from vbt_core.data.episode import EpisodeArrays
from vbt_core.data.transitions import TransitionDataset

CHUNK_EPISODES = 64
STEP_COLUMNS = (Step.episode_id, Step.dx, Step.dy, Step.dz, Step.gripper, Step.terminate,
                Step.terminal, Step.truncated)
FRAME_COLUMNS = (Frame.episode_id, Frame.wrist, Frame.overhead, Frame.ee_x, Frame.ee_y,
                 Frame.ee_z, Frame.gripper_closed)


def load_episodes(session: Session, episode_ids: Sequence[int]) -> list[EpisodeArrays]:
    """The episodes `episode_ids`, in that order, with frames decoded."""
    ids = [int(i) for i in episode_ids]
    loaded: dict[int, EpisodeArrays] = {}
    for start in range(0, len(ids), CHUNK_EPISODES):
        chunk = ids[start:start + CHUNK_EPISODES]
        steps = session.execute(select(*STEP_COLUMNS).where(Step.episode_id.in_(chunk))
                                .order_by(Step.episode_id, Step.index)).all()
        frames = session.execute(select(*FRAME_COLUMNS).where(Frame.episode_id.in_(chunk))
                                 .order_by(Frame.episode_id, Frame.index)).all()
        if frames:
            loaded.update(_assemble(chunk, steps, frames, decode_pngs([f.wrist for f in frames]),
                                    decode_pngs([f.overhead for f in frames])))
    missing = [i for i in ids if i not in loaded]
    if missing:
        raise LookupError(f"episode_ids: no stored steps for episodes {missing[:10]}")
    return [loaded[i] for i in ids]


def _assemble(chunk: Sequence[int], steps: list, frames: list, wrist: np.ndarray,
              overhead: np.ndarray) -> dict[int, EpisodeArrays]:
    step_ids = np.array([s.episode_id for s in steps])
    frame_ids = np.array([f.episode_id for f in frames])
    step_table = np.array([tuple(s[1:]) for s in steps], dtype=np.float64).reshape(-1, 7)
    proprio = np.array([tuple(f[3:]) for f in frames], dtype=np.float32).reshape(-1, 4)
    out = {}
    for episode_id in chunk:
        s = np.flatnonzero(step_ids == episode_id)
        f = np.flatnonzero(frame_ids == episode_id)
        if len(s) == 0:
            continue
        if len(f) != len(s) + 1:
            raise ValueError(f"episode {episode_id}: {len(s)} steps but {len(f)} frames in the store")
        rows = step_table[s]
        out[episode_id] = EpisodeArrays(
            episode_id=episode_id, wrist=wrist[f], overhead=overhead[f],
            ee_pos=proprio[f, :3], gripper_closed=proprio[f, 3],
            actions=rows[:, :5].astype(np.float32), terminated=rows[:, 5] > 0.5,
            truncated=rows[:, 6] > 0.5)
    return out


def episodes_spec(session: Session, episode_ids: Sequence[int]) -> EnvSpec:
    """The one contract the episodes were recorded under; ValueError if they differ."""
    configs = session.scalars(select(Episode.sim_config).where(Episode.id.in_(episode_ids)))
    specs = {EnvSpec.of(config) for config in configs}
    if len(specs) != 1:
        raise ValueError(f"episode_ids: recorded under {len(specs)} different contracts "
                         f"({sorted(map(str, specs))[:3]}); a dataset needs one")
    return specs.pop()


def load_transitions(session: Session, episode_ids: Sequence[int],
                     labels: Mapping[int, bool]) -> TransitionDataset:
    """Stacked transitions over `episode_ids`, rewarded by `labels` (episode id -> success)."""
    return TransitionDataset(load_episodes(session, episode_ids), labels, episodes_spec(session, episode_ids))


def load_dataset(session: Session, name: str, version: int | None = None,
                 split: str = "train") -> TransitionDataset:
    """A stored dataset's `split`, rewarded by the dataset's own label source."""
    if split not in SPLITS:
        raise ValueError(f"split: expected one of {', '.join(SPLITS)}, got {split!r}")
    dataset = get_dataset(session, name, version)
    ids = dataset_episode_ids(session, dataset.id, split)
    if not ids:
        raise LookupError(f"split: dataset {name!r} version {dataset.version} has no {split} episodes")
    return load_transitions(session, ids, episode_labels(session, ids, dataset.label_source))
