"""A small real store to export: scripted VBT episodes (terminated, with key events) and Play
episodes (most run into the step limit: truncated), 32x32 cameras, every episode voted on by
three labelers, and dataset "d" labelled by their majority, with a held-out split. One Play
episode is voted the opposite of what the simulator says (a VBT episode voted a failure would
leave the dataset: VBT keeps successes only), so rewards that followed the simulator instead
of the dataset's label source would show."""

from __future__ import annotations

from pathlib import Path

from sqlalchemy import func, select

from app.db.datasets import create_dataset
from app.db.label_queue import enqueue
from app.db.migrate import open_store
from app.db.models import Episode
from app.db.queries import get_or_create_user
from app.db.votes import cast_vote
from app.services.collection import collect_scripted
from tests.conftest import new_database
from vbt_core.sim import ShirtGraspEnv, SimConfig

SIZE = 32
DATASET = "d"
EPISODES = {"vbt": range(3), "play": range(2)}


def build_store(data_dir: Path) -> None:
    sessions = open_store(new_database(data_dir))
    env = ShirtGraspEnv(SimConfig(image_height=SIZE, image_width=SIZE))
    try:
        for protocol, seeds in EPISODES.items():
            list(collect_scripted(sessions, env, protocol, seeds))
    finally:
        env.close()
    with sessions.begin() as session:
        enqueue(session)
        labelers = [get_or_create_user(session, f"labeler-{i}", "labeler") for i in range(3)]
        episodes = session.execute(select(Episode.id, Episode.protocol, Episode.success).order_by(Episode.id)).all()
        overturned = next(e.id for e in episodes if e.protocol == "play")
        for episode in episodes:
            verdict = bool(episode.success) != (episode.id == overturned)
            for labeler, vote in zip(labelers, (verdict, verdict, not verdict)):
                cast_vote(session, episode.id, labeler, vote)
        steps = dict(session.execute(select(Episode.protocol, func.sum(Episode.num_steps)).group_by(Episode.protocol)).all())
        total = sum(steps.values())
        mix = {protocol: round(n / total, 4) for protocol, n in steps.items()}
        mix["vbt"] = round(1 - mix["play"], 4)
        create_dataset(session, DATASET, mix, total, holdout=0.4, seed=1, label_source="majority")
    sessions.kw["bind"].dispose()
