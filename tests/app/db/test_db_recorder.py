"""The recorder writes what the collection loop hands it, losslessly, and refuses bad input
without storing anything."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from sqlalchemy import func, select
from store_helpers import SIM_CONFIG, SIZE, record_synthetic, synthetic_obs, synthetic_step

from app.db.interrupted import beat, mark_interrupted
from app.db.loading import load_episodes
from app.db.models import Episode, Frame, KeyEvent, Step, User
from app.db.queries import get_or_create_user
from app.db import recorder
from app.db.recorder import EpisodeRecorder
from vbt_core.data.codec import decode_physics, decode_png
from vbt_core.protocols.events import KeyEvent as Event

ACTION = {"dx": 0.0, "dy": 0.0, "dz": -0.02, "gripper": 0, "terminate": 0}


def count(session, model) -> int:
    return session.scalar(select(func.count()).select_from(model))


def test_records_steps_frames_and_key_events(sessions):
    episode_id = record_synthetic(sessions, num_steps=4, seed=3)
    rec = EpisodeRecorder(sessions, "scripted")
    with sessions() as session:
        episode = session.get(Episode, episode_id)
        assert (episode.status, episode.num_steps, episode.success) == ("complete", 4, True)
        assert episode.operator.name == "scripted" and episode.operator.role == "operator"
        assert episode.ended_at is not None
        assert count(session, Step) == 4 and count(session, Frame) == 5
        last = session.get(Step, (episode_id, 3))
        assert (last.terminal, last.truncated, last.terminate, last.phase) == (True, False, 1.0, "failure")
        np.testing.assert_array_equal(decode_physics(last.physics), np.arange(8) + 3.0)
        assert decode_png(session.get(Frame, (episode_id, 4)).wrist)[0, 0, 0] == 3 * 7 + 4
    rec.start("vbt", 9, SIM_CONFIG, synthetic_obs(9, 0))
    rec.record(synthetic_step(0, ACTION, synthetic_obs(9, 1), key_events=[Event(0, "missed_grasp")]))
    rec.record(synthetic_step(1, ACTION, synthetic_obs(9, 2), key_events=[Event(1, "recovery_open")]))
    with sessions() as session:
        assert count(session, User) == 1  # the same "scripted" user
        kinds = session.scalars(select(KeyEvent.kind).order_by(KeyEvent.step)).all()
        assert kinds == ["missed_grasp", "recovery_open"]


def test_displacements_are_stored_as_the_env_clips_them(sessions):
    """The runner hands the recorder the action the env executed; the recorder stores it as
    it is and refuses one the env could not have executed."""
    from vbt_core.protocols.runner import EpisodeRunner
    from vbt_core.sim import ShirtGraspEnv, SimConfig

    env = ShirtGraspEnv(SimConfig(image_height=SIZE, image_width=SIZE, settle_steps=10))
    rec = EpisodeRecorder(sessions, "alice")
    runner = EpisodeRunner(env, sink=rec)
    runner.start("success", 0)
    episode_id = rec.episode_id
    runner.step({**ACTION, "dx": 0.2, "dy": -0.3})
    env.close()
    with sessions() as session:
        step = session.get(Step, (episode_id, 0))
        assert (step.dx, step.dy, step.dz) == (0.05, -0.05, -0.02)
    with pytest.raises(ValueError, match=r"action.dx: expected metres within \+-0.05"):
        rec.record(synthetic_step(1, {**ACTION, "dx": 0.2}, synthetic_obs(0, 2)))
    with sessions() as session:
        assert count(session, Step) == 1


@pytest.mark.parametrize("call, message", [
    (lambda r: r.record(synthetic_step(0, {**ACTION, "gripper": 2}, synthetic_obs(0, 1))), "action.gripper"),
    (lambda r: r.record(synthetic_step(0, {"dx": 0}, synthetic_obs(0, 1))), "missing"),
    (lambda r: r.record(synthetic_step(0, ACTION, {"wrist": None})), "obs"),
    (lambda r: r.record(synthetic_step(0, ACTION, {**synthetic_obs(0, 1), "wrist": np.zeros((8, 8, 3), np.uint8)})),
     "obs.wrist"),
    (lambda r: r.record(synthetic_step(1, ACTION, synthetic_obs(0, 1))), "step.index"),
    (lambda r: r.record(synthetic_step(0, ACTION, synthetic_obs(0, 1), key_events=[Event(5, "missed_grasp")])),
     "key_event.step"),
    (lambda r: r.finish("done", success=True, lift_fraction=1.0), "status"),
    (lambda r: r.finish("complete", success=True, lift_fraction=1.0), "at least one step"),
])
def test_bad_input_names_the_field_and_stores_nothing(sessions, call, message):
    rec = EpisodeRecorder(sessions, "scripted")
    episode_id = rec.start("vbt", 0, SIM_CONFIG, synthetic_obs(0, 0))
    with pytest.raises(ValueError, match=message):
        call(rec)
    with sessions() as session:
        assert count(session, Step) == 0 and count(session, KeyEvent) == 0
        assert session.get(Episode, episode_id).status == "recording"


def test_misuse_of_the_sequence_is_refused(sessions):
    rec = EpisodeRecorder(sessions, "scripted")
    with pytest.raises(RuntimeError, match="start"):
        rec.record(synthetic_step(0, ACTION, synthetic_obs(0, 1)))
    with pytest.raises(ValueError, match="protocol"):
        rec.start("dance", 0, SIM_CONFIG, synthetic_obs(0, 0))
    rec.start("vbt", 0, SIM_CONFIG, synthetic_obs(0, 0))
    with pytest.raises(RuntimeError, match="still recording"):
        rec.start("vbt", 1, SIM_CONFIG, synthetic_obs(1, 0))
    rec.record(synthetic_step(0, {**ACTION, "terminate": 1}, synthetic_obs(0, 1), terminated=True))
    with pytest.raises(RuntimeError, match="already terminated"):
        rec.record(synthetic_step(1, ACTION, synthetic_obs(0, 2)))
    rec.finish("discarded")
    with sessions() as session:
        assert session.scalar(select(Episode.status)) == "discarded"


def test_the_sweep_takes_only_episodes_whose_writer_went_quiet(sessions):
    quiet, live = EpisodeRecorder(sessions, "scripted"), EpisodeRecorder(sessions, "scripted")
    quiet_id = quiet.start("vbt", 0, SIM_CONFIG, synthetic_obs(0, 0))
    live_id = live.start("vbt", 1, SIM_CONFIG, synthetic_obs(1, 0))
    assert mark_interrupted(sessions, timeout_s=60) == 0, "both beat at start"
    time.sleep(0.3)
    live.record(synthetic_step(0, ACTION, synthetic_obs(1, 1)))  # a stored step is a heartbeat
    assert mark_interrupted(sessions, timeout_s=0.2) == 1
    with sessions() as session:
        assert session.get(Episode, quiet_id).status == "incomplete"
        assert session.get(Episode, live_id).status == "recording"
    resumed = EpisodeRecorder(sessions, "scripted")
    resumed.resume(quiet_id)  # another tab picks it up
    with pytest.raises(RuntimeError, match="no longer this tab's"):  # swept while it stalled: refused
        quiet.record(synthetic_step(0, ACTION, synthetic_obs(0, 1)))
    assert quiet.episode_id is None, "it let go: the tab can resume or start another"
    with sessions() as session:
        assert session.get(Episode, quiet_id).status == "recording", "the resuming tab's, untouched"
    resumed.interrupt()
    with sessions() as session:
        assert session.get(Episode, quiet_id).num_steps == 0
        assert session.scalar(select(func.count()).select_from(Step).where(Step.episode_id == quiet_id)) == 0
    time.sleep(0.3)
    beat(sessions, [live_id])  # what `vbt serve` does for a cockpit tab whose operator is thinking
    assert mark_interrupted(sessions, timeout_s=0.2) == 0


def test_a_buffered_rollout_is_stored_whole_at_its_end_or_not_at_all(sessions):
    """An A/B rollout's recorder holds its steps and writes them with the episode's end: the
    same rows as a step-by-step recording; nothing but frame 0 before; nothing past a sweep."""
    def play(rec, seed, steps=3, end=True):
        episode_id = rec.start("evaluation", seed, SIM_CONFIG, synthetic_obs(seed, 0))
        for i in range(steps):
            rec.record(synthetic_step(i, ACTION, synthetic_obs(seed, i + 1), key_events=[Event(i, "recovery_open")]
                                      if i == 1 else (), physics=np.arange(8.0) + i))
        if end:
            rec.finish("complete", success=False, lift_fraction=0.25)
        return episode_id

    def rows(episode_id):
        with sessions() as session:
            return ([(s.index, s.dz, s.phase, s.physics) for s in session.scalars(
                        select(Step).where(Step.episode_id == episode_id).order_by(Step.index))],
                    [(f.index, f.wrist, f.overhead) for f in session.scalars(
                        select(Frame).where(Frame.episode_id == episode_id).order_by(Frame.index))],
                    session.scalars(select(KeyEvent.step).where(KeyEvent.episode_id == episode_id)).all(),
                    session.get(Episode, episode_id).num_steps)

    step_by_step = play(EpisodeRecorder(sessions, "evaluator"), 5)
    buffered = EpisodeRecorder(sessions, "evaluator", buffered=True)
    assert rows(play(buffered, 5)) == rows(step_by_step)

    mid_episode = play(buffered, 6, end=False)
    steps, frames, events, num_steps = rows(mid_episode)
    assert (steps, [f[0] for f in frames], events, num_steps) == ([], [0], [], 0), "before its end, only frame 0"
    time.sleep(0.3)
    assert mark_interrupted(sessions, timeout_s=0.2) == 1  # its worker died: the sweep takes it
    with pytest.raises(RuntimeError, match="no longer this tab's"):
        buffered.finish("complete", success=False, lift_fraction=0.25)
    assert rows(mid_episode) == ([], frames, [], 0), "nothing of it written past the sweep"


def test_a_buffered_rollout_beats_while_it_plays(sessions, monkeypatch):
    monkeypatch.setattr(recorder, "HEARTBEAT_S", 0.1)
    rec = EpisodeRecorder(sessions, "evaluator", buffered=True)
    rec.start("evaluation", 1, SIM_CONFIG, synthetic_obs(1, 0))
    for i in range(3):
        time.sleep(0.15)
        rec.record(synthetic_step(i, ACTION, synthetic_obs(1, i + 1)))
    assert mark_interrupted(sessions, timeout_s=0.2) == 0, "alive while it plays, though no step is stored yet"


def test_real_simulator_episode_round_trips_losslessly(sessions):
    from vbt_core.protocols.runner import EpisodeRunner
    from vbt_core.sim import ShirtGraspEnv, SimConfig

    config = SimConfig()
    env = ShirtGraspEnv(config)
    try:
        rec = EpisodeRecorder(sessions, "scripted")
        runner = EpisodeRunner(env, sink=rec)
        seen, states = [runner.start("vbt", 0)], []
        episode_id = rec.episode_id
        for _ in range(3):
            step = runner.step(ACTION)
            states.append(env.get_state().physics)
            seen.append(step.observation)
        rec.finish("complete", success=step.info["success"], lift_fraction=step.info["lift_fraction"])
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


def test_two_processes_creating_one_account_at_once_share_it(sessions):
    """The second of two concurrent first episodes by one system account (two evaluation
    helpers at once) sees no account, then inserts while the first is still open: it waits,
    and takes the first's account rather than failing on the unique name."""
    inserted, commit, ids, errors = threading.Event(), threading.Event(), {}, []

    def first():
        with sessions.begin() as session:
            ids["first"] = get_or_create_user(session, "evaluator").id
            inserted.set()
            commit.wait(30)

    def second():
        try:
            with sessions.begin() as session:
                ids["second"] = get_or_create_user(session, "evaluator").id
        except Exception as error:  # noqa: BLE001 - the test reports what the second process met
            errors.append(error)

    threads = [threading.Thread(target=first), threading.Thread(target=second)]
    threads[0].start()
    assert inserted.wait(30)
    threads[1].start()
    time.sleep(1.0)  # the second has looked, found nothing and is waiting on the first's insert
    commit.set()
    for thread in threads:
        thread.join(60)
    assert errors == [] and ids["first"] == ids["second"]
    with sessions() as session:
        assert session.scalar(select(func.count()).select_from(User).where(User.name == "evaluator")) == 1
