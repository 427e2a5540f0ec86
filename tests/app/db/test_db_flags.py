"""Quality flags in the store: computed when an episode is saved, from what was stored (the same
flags the live trace raises); a backfill computes them for episodes stored without, keeping a
dismissed flag dismissed; a decided majority against the simulator is flagged."""

from __future__ import annotations

import pytest
from sqlalchemy import select, update
from store_helpers import record_synthetic

from app.db.flags import backfill, flag_episode
from app.db.models import Episode, EpisodeFlag, LabelRequest, Vote, utcnow
from app.db.queries import EpisodeFilter, count_episodes, get_or_create_user
from app.services.collection import record_episode
from vbt_core.data.flags import quality_flags
from vbt_core.protocols.perturbed import PerturbingOperator, play
from vbt_core.sim import ShirtGraspEnv, SimConfig


@pytest.fixture(scope="module")
def env():
    env = ShirtGraspEnv(SimConfig(image_height=32, image_width=32))
    yield env
    env.close()


def stored_flags(sessions, episode_id):
    with sessions() as session:
        return [(f.name, f.start_step, f.end_step) for f in session.scalars(
            select(EpisodeFlag).where(EpisodeFlag.episode_id == episode_id).order_by(EpisodeFlag.start_step))]


def test_a_saved_episode_is_flagged_from_what_the_store_kept(sessions, env):
    operator = PerturbingOperator(1000, "jitter")
    episode_id, _ = record_episode(sessions, env, "success", 1000, operator.source("success", env))
    live, injected = play(env, "success", 1000, "jitter")
    assert injected == operator.injected
    assert stored_flags(sessions, episode_id) == [(f.name, f.start, f.end) for f in quality_flags(live)]
    assert ("jitter", *injected) in stored_flags(sessions, episode_id)
    with sessions() as session:
        assert session.get(Episode, episode_id).flagged_at is not None
        assert count_episodes(session, EpisodeFilter(flag="jitter")) == 1
        assert count_episodes(session, EpisodeFilter(flag="idle")) == 0


def test_backfill_flags_the_unflagged_and_keeps_a_dismissed_flag_dismissed(sessions):
    episode_id = record_synthetic(sessions, "success", num_steps=12)  # gripper toggles every step: chatter
    assert "chatter" in [name for name, *_ in stored_flags(sessions, episode_id)]
    reviewer = None
    with sessions.begin() as session:
        reviewer = get_or_create_user(session, "rev", "researcher").id
        session.execute(update(EpisodeFlag).where(EpisodeFlag.name == "chatter")
                        .values(dismissed_at=utcnow(), dismissed_by=reviewer))
        session.execute(update(Episode).values(flagged_at=None))
    assert backfill(sessions) == 1
    assert backfill(sessions) == 0  # nothing left unflagged
    with sessions() as session:
        chatter = session.scalar(select(EpisodeFlag).where(EpisodeFlag.name == "chatter"))
        assert chatter.dismissed_by == reviewer, "recomputed, the dismissed flag stays dismissed"
        assert count_episodes(session, EpisodeFilter(flag="chatter")) == 0
    assert backfill(sessions, everything=True) == 1


def test_a_majority_against_the_simulator_is_flagged(sessions):
    episode_id = record_synthetic(sessions, "success", num_steps=3, success=True)
    with sessions.begin() as session:
        session.add(LabelRequest(episode_id=episode_id, num_votes=3))
        for i in range(3):
            session.add(Vote(episode_id=episode_id, labeler_id=get_or_create_user(session, f"l{i}", "labeler").id,
                             slot=i + 1, success=False))
    with sessions.begin() as session:
        names = [f.name for f in flag_episode(session, episode_id)]
    assert "label_vs_sim" in names
