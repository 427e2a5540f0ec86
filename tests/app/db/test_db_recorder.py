"""The recorder writes what the collection loop hands it, losslessly, and refuses bad input
without storing anything."""

from __future__ import annotations

import socket
import subprocess
import sys

import numpy as np
import pytest
from sqlalchemy import func, select
from store_helpers import record_synthetic, synthetic_obs

from app.db.interrupted import mark_interrupted
from app.db.loading import load_episodes
from app.db.models import Episode, Frame, KeyEvent, Step, User
from app.db.recorder import EpisodeRecorder
from vbt_core.data.codec import decode_physics, decode_png

ACTION = {"dx": 0.0, "dy": 0.0, "dz": -0.02, "gripper": 0, "terminate": 0}


def count(session, model) -> int:
    return session.scalar(select(func.count()).select_from(model))


def test_records_steps_frames_and_key_events(sessions):
    episode_id = record_synthetic(sessions, num_steps=4, seed=3)
    rec = EpisodeRecorder(sessions)
    with sessions() as session:
        episode = session.get(Episode, episode_id)
        assert (episode.status, episode.num_steps, episode.success) == ("complete", 4, True)
        assert episode.operator.name == "scripted" and episode.operator.role == "operator"
        assert episode.ended_at is not None and episode.recorder is None
        assert count(session, Step) == 4 and count(session, Frame) == 5
        last = session.get(Step, (episode_id, 3))
        assert (last.terminal, last.truncated, last.terminate, last.phase) == (True, False, 1.0, "failure")
        np.testing.assert_array_equal(decode_physics(last.physics), np.arange(8) + 3.0)
        assert decode_png(session.get(Frame, (episode_id, 4)).wrist)[0, 0, 0] == 3 * 7 + 4
    rec.start("vbt", "scripted", 9, {}, synthetic_obs(9, 0))
    rec.record_step(ACTION, -0.01, False, False, synthetic_obs(9, 1), {}, "failure", np.zeros(3))
    rec.key_event(0, "missed_grasp")
    rec.key_event(1, "recovery_open")
    with sessions() as session:
        assert count(session, User) == 1  # the same "scripted" user
        kinds = session.scalars(select(KeyEvent.kind).order_by(KeyEvent.step)).all()
        assert kinds == ["missed_grasp", "recovery_open"]


def test_displacements_are_stored_as_the_env_clips_them(sessions):
    rec = EpisodeRecorder(sessions)
    episode_id = rec.start("success", "alice", 0, {"max_delta": 0.05}, synthetic_obs(0, 0))
    rec.record_step({**ACTION, "dx": 0.2, "dy": -0.3}, -0.01, False, False, synthetic_obs(0, 1),
                    {}, "success", np.zeros(3))
    with sessions() as session:
        step = session.get(Step, (episode_id, 0))
        assert (step.dx, step.dy, step.dz) == (0.05, -0.05, -0.02)


@pytest.mark.parametrize("call, message", [
    (lambda r: r.record_step({**ACTION, "gripper": 2}, 0, False, False, synthetic_obs(0, 1), {}, "p",
                             np.zeros(3)), "action.gripper"),
    (lambda r: r.record_step({"dx": 0}, 0, False, False, synthetic_obs(0, 1), {}, "p", np.zeros(3)),
     "missing"),
    (lambda r: r.record_step(ACTION, 0, False, False, {"wrist": None}, {}, "p", np.zeros(3)), "obs"),
    (lambda r: r.key_event(5, "missed_grasp"), "key_event.step"),
    (lambda r: r.finish("done", success=True, lift_fraction=1.0), "status"),
    (lambda r: r.finish("complete", success=True, lift_fraction=1.0), "at least one step"),
])
def test_bad_input_names_the_field_and_stores_nothing(sessions, call, message):
    rec = EpisodeRecorder(sessions)
    episode_id = rec.start("vbt", "scripted", 0, {}, synthetic_obs(0, 0))
    with pytest.raises(ValueError, match=message):
        call(rec)
    with sessions() as session:
        assert count(session, Step) == 0 and count(session, KeyEvent) == 0
        assert session.get(Episode, episode_id).status == "recording"


def test_misuse_of_the_sequence_is_refused(sessions):
    rec = EpisodeRecorder(sessions)
    with pytest.raises(RuntimeError, match="start"):
        rec.record_step(ACTION, 0, False, False, synthetic_obs(0, 1), {}, "p", np.zeros(3))
    with pytest.raises(ValueError, match="protocol"):
        rec.start("dance", "scripted", 0, {}, synthetic_obs(0, 0))
    rec.start("vbt", "scripted", 0, {}, synthetic_obs(0, 0))
    with pytest.raises(RuntimeError, match="still recording"):
        rec.start("vbt", "scripted", 1, {}, synthetic_obs(1, 0))
    rec.record_step({**ACTION, "terminate": 1}, 0, True, False, synthetic_obs(0, 1), {}, "p", np.zeros(3))
    with pytest.raises(RuntimeError, match="already terminated"):
        rec.record_step(ACTION, 0, False, False, synthetic_obs(0, 2), {}, "p", np.zeros(3))
    rec.finish("discarded")
    with sessions() as session:
        assert session.scalar(select(Episode.status)) == "discarded"


def test_mark_interrupted_spares_a_live_recorder(sessions):
    rec = EpisodeRecorder(sessions)
    episode_id = rec.start("vbt", "scripted", 0, {}, synthetic_obs(0, 0))
    assert mark_interrupted(sessions) == 0  # this process is alive and still writing
    with sessions.begin() as session:
        session.get(Episode, episode_id).recorder = "another-host:1"
    assert mark_interrupted(sessions) == 0  # another host cleans up its own
    finished = subprocess.Popen([sys.executable, "-c", "pass"])
    finished.wait()
    with sessions.begin() as session:
        session.get(Episode, episode_id).recorder = f"{socket.gethostname()}:{finished.pid}"
    assert mark_interrupted(sessions) == 1
    with sessions() as session:
        assert session.get(Episode, episode_id).status == "incomplete"


def test_real_simulator_episode_round_trips_losslessly(sessions):
    from vbt_core.sim import ShirtGraspEnv, SimConfig

    config = SimConfig()
    env = ShirtGraspEnv(config)
    try:
        obs = env.reset(seed=0)
        seen, states = [obs], []
        rec = EpisodeRecorder(sessions)
        episode_id = rec.start("vbt", "scripted", 0, config.to_dict(), obs)
        for _ in range(3):
            obs, reward, terminated, truncated, info = env.step(ACTION)
            states.append(env.get_state().physics)
            rec.record_step(ACTION, reward, terminated, truncated, obs, info, "failure", states[-1])
            seen.append(obs)
        rec.finish("complete", success=info["success"], lift_fraction=info["lift_fraction"])
    finally:
        env.close()
    [episode] = load_episodes(sessions(), [episode_id])
    for key in ("wrist", "overhead"):
        np.testing.assert_array_equal(episode.__getattribute__(key), np.stack([o[key] for o in seen]))
    np.testing.assert_allclose(episode.ee_pos, np.stack([o["ee_pos"] for o in seen]))
    with sessions() as session:
        stored = session.scalars(select(Step.physics).order_by(Step.index)).all()
        config_back = session.get(Episode, episode_id).sim_config
    for blob, state in zip(stored, states, strict=True):
        np.testing.assert_array_equal(decode_physics(blob), state)
    assert SimConfig.from_dict(config_back) == config
