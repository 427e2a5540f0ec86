"""Episodes as the store keeps them, for export: frames as PNG bytes, physics blobs, key
events and votes, read a few episodes at a time so an export never holds a dataset.

Unlike `loading.py` (training), nothing is decoded here: a format that embeds PNGs copies the
stored bytes, and one that needs pixels decodes them as it writes.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator, Mapping, Sequence

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.db.models import CAMERAS, Episode, Frame, KeyEvent, Step, Vote
from vbt_core.data.stored_episode import StoredEpisode
from vbt_core.protocols import PROTOCOLS

CHUNK_EPISODES = 16


def _grouped(rows) -> dict[int, list]:
    grouped = defaultdict(list)
    for row in rows:
        grouped[row[0]].append(row)
    return grouped


def stored_episodes(session: Session, splits: Mapping[int, str], labels: Mapping[int, bool], label_source: str,
                    physics: bool) -> Iterator[StoredEpisode]:
    """The episodes `splits` names (episode id -> split), in its order, labelled by `labels`
    (under `label_source`); their physics states too if `physics`."""
    ids = list(splits)
    missing = [i for i in ids if i not in labels]
    if missing:
        raise ValueError(f"label_source: episodes {missing[:10]} have no {label_source} label")
    step_columns = [Step.episode_id, Step.dx, Step.dy, Step.dz, Step.gripper, Step.terminate, Step.terminal,
                    Step.truncated] + ([Step.physics] if physics else [])
    for start in range(0, len(ids), CHUNK_EPISODES):
        chunk = ids[start:start + CHUNK_EPISODES]
        episodes = {r.id: r for r in session.execute(
            select(Episode.id, Episode.protocol, Episode.seed, Episode.sim_config, Episode.success)
            .where(Episode.id.in_(chunk)))}
        steps = _grouped(session.execute(select(*step_columns).where(Step.episode_id.in_(chunk))
                                         .order_by(Step.episode_id, Step.index)))
        frames = _grouped(session.execute(
            select(Frame.episode_id, Frame.wrist, Frame.overhead, Frame.ee_x, Frame.ee_y, Frame.ee_z,
                   Frame.gripper_closed).where(Frame.episode_id.in_(chunk)).order_by(Frame.episode_id, Frame.index)))
        events = _grouped(session.execute(select(KeyEvent.episode_id, KeyEvent.step, KeyEvent.kind)
                                          .where(KeyEvent.episode_id.in_(chunk))
                                          .order_by(KeyEvent.episode_id, KeyEvent.step, KeyEvent.id)))
        votes = _grouped(session.execute(select(Vote.episode_id, Vote.success).where(Vote.episode_id.in_(chunk))
                                         .order_by(Vote.episode_id, Vote.slot)))
        for episode_id in chunk:
            yield _episode(episodes[episode_id], steps[episode_id], frames[episode_id], events[episode_id],
                           votes[episode_id], splits[episode_id], labels[episode_id], label_source, physics)


def _episode(episode, steps: Sequence, frames: Sequence, events: Sequence, votes: Sequence, split: str,
             label: bool, label_source: str, physics: bool) -> StoredEpisode:
    table = np.array([tuple(s[1:8]) for s in steps], np.float64).reshape(-1, 7)
    proprio = np.array([tuple(f[3:7]) for f in frames], np.float32).reshape(-1, 4)
    return StoredEpisode(
        episode_id=episode.id, protocol=episode.protocol, task=PROTOCOLS[episode.protocol].instruction,
        split=split, label=bool(label), label_source=label_source, simulator_success=episode.success,
        votes=tuple(bool(v.success) for v in votes), key_events=tuple((e.step, e.kind) for e in events),
        seed=episode.seed, sim_config=episode.sim_config, actions=table[:, :5].astype(np.float32),
        terminated=table[:, 5] > 0.5, truncated=table[:, 6] > 0.5, ee_pos=proprio[:, :3],
        gripper_closed=proprio[:, 3], frames={camera: [getattr(f, camera) for f in frames] for camera in CAMERAS},
        physics=[s.physics for s in steps] if physics else None)
