"""The cockpit's logic on a real SQLite store: record, discard, interrupt, resume; a gizmo walk
that a revoked token stops; the admin token file gone at its first cockpit login."""

import numpy as np
import pytest
from sqlalchemy import select, text

from app.auth import ADMIN_TOKEN_FILE, add_user, authenticate, ensure_admin, revoke_token, rotate_token
from app.db.migrate import open_store
from app.db.models import Episode, KeyEvent, Step
from app.server import cockpit_callbacks
from app.teleop.cockpit import TokenRevoked, walk_to
from app.teleop.session import StepNotStored, TeleopSession
from tests.conftest import new_database
from vbt_core.contract import Action
from vbt_core.data.codec import encode_physics
from vbt_core.sim import SimConfig

CONFIG = SimConfig(image_height=32, image_width=32)


@pytest.fixture
def sessions(tmp_path):
    return open_store(new_database(tmp_path))


def stored(sessions, episode_id):
    with sessions() as s:
        episode = s.get(Episode, episode_id)
        steps = s.scalars(select(Step).where(Step.episode_id == episode_id).order_by(Step.index)).all()
        events = [(e.step, e.kind) for e in s.scalars(select(KeyEvent).where(KeyEvent.episode_id == episode_id))]
        return episode, steps, sorted(events)


def test_nothing_is_stored_before_start_and_discard_keeps_the_episode(sessions):
    session = TeleopSession(sessions, "alice", CONFIG)
    session.new_scene(3)
    session.act(dz=-0.03)  # previewing: not recorded
    view = session.start("vbt")
    assert view.recording and view.step == 0, "start re-draws the scene the operator previewed"
    session.act(dx=0.02)
    episode_id = view.episode_id
    session.discard()
    episode, steps, _ = stored(sessions, episode_id)
    assert episode.status == "discarded" and len(steps) == 1
    with pytest.raises(RuntimeError):
        session.discard()
    session.close()


def test_interrupted_episode_resumes_where_it_stopped(sessions):
    session = TeleopSession(sessions, "bob", CONFIG)
    session.new_scene(5)
    episode_id = session.start("vbt").episode_id
    for _ in range(8):
        session.act(dz=-0.04)
    session.act(gripper=1)  # close on whatever is below
    before = session.view()
    session.close()  # the tab went away
    episode, steps, _ = stored(sessions, episode_id)
    assert episode.status == "incomplete" and len(steps) == 9

    again = TeleopSession(sessions, "bob", CONFIG)
    with pytest.raises(ValueError, match="no such episode"):
        TeleopSession(sessions, "mallory", CONFIG).resume(episode_id)
    view = again.resume(episode_id)
    assert view.recording and view.step == 9 and view.gripper_closed == 1
    np.testing.assert_allclose(view.ee_pos, before.ee_pos, atol=1e-6)
    for _ in range(3):
        again.act(dz=0.05)
    view = again.terminate()
    assert view.ended and not view.recording
    episode, steps, _ = stored(sessions, episode_id)
    assert episode.status == "complete" and [s.index for s in steps] == list(range(13))
    again.close()


def test_an_episode_recorded_before_the_simulator_slept_resumes_in_the_simulator_it_ran_in(sessions):
    """An incomplete episode of an awake simulator (stored before sleeping existed: no `sleep`
    key) resumes, in a cockpit whose simulator sleeps (SimConfig.sleep), in its own simulator,
    where its stored state fits, and steps on there; the next new scene is the cockpit's again.
    A resume that cannot restore leaves the episode incomplete, not stuck recording."""
    awake = SimConfig(image_height=32, image_width=32, sleep=False)
    session = TeleopSession(sessions, "dora", awake)
    session.new_scene(5)
    episode_id = session.start("vbt").episode_id
    for _ in range(3):
        session.act(dz=-0.04)
    session.close()
    with sessions.begin() as s:
        episode = s.get(Episode, episode_id)
        episode.sim_config = {k: v for k, v in episode.sim_config.items() if k != "sleep"}

    sleeping = SimConfig(image_height=32, image_width=32, sleep=True)
    again = TeleopSession(sessions, "dora", sleeping)
    view = again.resume(episode_id)
    assert view.step == 3 and again.env.config == awake
    again.act(dz=0.04)
    again.discard()
    new_id = again.start("vbt").episode_id  # Start straight after: a new episode, in the cockpit's simulator
    assert again.env.config == sleeping and stored(sessions, new_id)[0].sim_config["sleep"] is True
    again.discard()
    assert again.new_scene(6) and again.env.config == sleeping
    again.close()

    broken = TeleopSession(sessions, "dora", sleeping)
    broken.new_scene(5)
    episode_id = broken.start("vbt").episode_id
    broken.act(dz=-0.04)
    broken.close()
    with sessions.begin() as s:  # a state of some other scene's size
        s.execute(text("UPDATE steps SET physics = :p WHERE episode_id = :e"),
                  {"p": encode_physics(np.zeros(10)), "e": episode_id})
    failing = TeleopSession(sessions, "dora", sleeping)
    with pytest.raises(ValueError, match="state: expected shape"):
        failing.resume(episode_id)
    assert stored(sessions, episode_id)[0].status == "incomplete"
    failing.close()


def test_resuming_an_episode_whose_last_step_ended_it_finishes_it(sessions):
    session = TeleopSession(sessions, "cora", CONFIG)
    session.new_scene(6)
    episode_id = session.start("success").episode_id
    session.act(dz=-0.04)
    session.runner.step(Action(0.0, 0.0, 0.0, 0, 1))  # the terminal step is stored, then the tab dies
    session.close()
    episode, steps, _ = stored(sessions, episode_id)
    assert episode.status == "incomplete" and len(steps) == 2 and steps[-1].terminate == 1

    view = TeleopSession(sessions, "cora", CONFIG).resume(episode_id)
    assert view.ended and not view.recording and "had already ended at step 2" in view.message
    episode, steps, _ = stored(sessions, episode_id)
    assert episode.status == "complete" and len(steps) == 2, "finished, with no step added"
    assert episode.success is False and episode.operator_success is None and episode.conforms is not None


def collected(sessions, seed: int):
    """Scripted collection of VBT in scene `seed`: (episode id, result)."""
    from app.services.collection import collect_scripted
    from vbt_core.sim import ShirtGraspEnv

    env = ShirtGraspEnv(CONFIG)
    [(episode_id, result)] = list(collect_scripted(sessions, env, "vbt", range(seed, seed + 1)))
    env.close()
    return episode_id, result


def pressed(sessions, operator: str, seed: int, before_act=lambda session, action: None):
    """The same scripted play pressed into a cockpit session, `before_act` called before each
    press: (episode id, the last view)."""
    from vbt_core.protocols.scripted import ScriptedOperator

    session = TeleopSession(sessions, operator, CONFIG)
    session.new_scene(seed)
    episode_id = session.start("vbt").episode_id
    for action in ScriptedOperator(seed).actions("vbt", session.env):
        before_act(session, action)
        if (view := session.act(**action.to_dict())).ended:
            break
    session.close()
    return episode_id, view


def step_rows(steps) -> list[tuple]:
    return [(s.index, s.dx, s.dy, s.dz, s.gripper, s.terminate, s.phase, s.reward) for s in steps]


def test_the_cockpit_stores_what_collection_stores_for_the_same_play(sessions):
    """One episode loop: the scripted VBT play, pressed into the cockpit, stores the same
    actions, phases and key events as scripted collection of that scene."""
    collected_id, result = collected(sessions, 4)
    episode_id, view = pressed(sessions, "dana", 4)
    assert "Yours today: 1 saved, 1 of them conforming (100%)" in view.message, "the scripted episode is not dana's"
    collected_episode, want_steps, want_events = stored(sessions, collected_id)
    episode, steps, events = stored(sessions, episode_id)
    assert episode.status == "complete" and episode.success == result.success
    assert collected_episode.conforms is episode.conforms is result.conforms is True, "the protocol's verdict is stored"
    assert {k for _, k in want_events} >= {"missed_grasp", "recovery_open", "successful_grasp"}
    assert events == want_events and step_rows(steps) == step_rows(want_steps)


# A trigger that makes each store refuse to insert step `index`, and its removal.
REFUSE_STEP = {
    "sqlite": ['CREATE TRIGGER fail_step BEFORE INSERT ON steps WHEN NEW."index" = {index} '
               "BEGIN SELECT RAISE(ABORT, 'disk I/O error (injected)'); END"],
    "postgresql": ['CREATE FUNCTION fail_step() RETURNS trigger LANGUAGE plpgsql AS $$ BEGIN '
                   'IF NEW."index" = {index} THEN RAISE EXCEPTION \'disk I/O error (injected)\'; END IF; '
                   "RETURN NEW; END $$",
                   "CREATE TRIGGER fail_step BEFORE INSERT ON steps FOR EACH ROW EXECUTE FUNCTION fail_step()"]}
STOP_REFUSING = {"sqlite": ["DROP TRIGGER fail_step"],
                 "postgresql": ["DROP TRIGGER fail_step ON steps", "DROP FUNCTION fail_step"]}


def test_a_step_the_store_refuses_is_undone_and_retried_with_no_hole(sessions):
    """The store fails twice mid-episode (a real database error, from a trigger): each time the
    operator is told, the simulator and the guide go back to before the step, and the retry
    stores it; the episode is step for step the one collection stores for that play."""
    collected_id, _ = collected(sessions, 4)
    failed = []

    def fail_once(session, action):
        index = session.env.step_count
        if index not in (5, 12) or index in failed:
            return
        with sessions.begin() as s:
            for statement in REFUSE_STEP[s.bind.dialect.name]:
                s.execute(text(statement.format(index=index)))
        phases = list(session.runner.protocol.phase_per_step)
        with pytest.raises(StepNotStored, match=f"step {index} was not stored.*try again"):
            session.act(**action.to_dict())
        assert session.view().step == index and session.runner.protocol.phase_per_step == phases
        with sessions.begin() as s:
            for statement in STOP_REFUSING[s.bind.dialect.name]:
                s.execute(text(statement))
        failed.append(index)

    episode_id, _ = pressed(sessions, "erin", 4, before_act=fail_once)
    assert failed == [5, 12]
    _, want_steps, want_events = stored(sessions, collected_id)
    episode, steps, events = stored(sessions, episode_id)
    assert episode.status == "complete" and events == want_events and step_rows(steps) == step_rows(want_steps)


def test_two_sessions_have_separate_simulators(sessions):
    a, b = TeleopSession(sessions, "ann", CONFIG), TeleopSession(sessions, "ben", CONFIG)
    a.new_scene(1)
    b.new_scene(1)
    a.start("vbt")
    b.start("success")
    for _ in range(3):
        a.act(dx=0.05)
    assert a.view().step == 3 and b.view().step == 0
    assert not np.allclose(a.view().ee_pos, b.view().ee_pos)
    a.close()
    b.close()


def test_a_saved_episode_shows_the_values_of_the_newest_checkpoint_with_a_q(sessions, tmp_path):
    from dataclasses import replace

    from app.services.collection import collect_scripted
    from app.db.datasets import create_dataset
    from app.services.training import train_on_dataset
    from vbt_core.learn import NetConfig, TrainConfig
    from vbt_core.sim import ShirtGraspEnv

    env = ShirtGraspEnv(CONFIG)
    list(collect_scripted(sessions, env, "vbt", range(2)))
    env.close()
    with sessions.begin() as s:
        create_dataset(s, "d", {"vbt": 1.0}, steps=60)
    tiny = NetConfig(image_size=16, channels=(4,), blocks=(0,), feature_dim=8, hidden_dims=(16,))
    config = TrainConfig(algo="iql", steps=4, batch_size=8, net=tiny, log_every=4, checkpoint_every=4)

    session = TeleopSession(sessions, "carol", CONFIG)
    session.new_scene(9)
    session.start("vbt")
    session.act(dz=-0.05)
    assert session.terminate().extra.get("values") is None, "no checkpoint yet: nothing to show"

    train_on_dataset(sessions, tmp_path, "d", config)  # registers its checkpoint
    newest = train_on_dataset(sessions, tmp_path, "d", replace(config, algo="bc"))  # BC learns no Q
    assert newest.algo == "bc"
    session.new_scene(9)
    episode_id = session.start("vbt").episode_id
    for _ in range(3):
        session.act(dz=-0.05)
    values = session.terminate().extra["values"]
    assert values["episode_id"] == episode_id and len(values["q"]) == len(values["v"]) == 4
    assert all(np.isfinite(values["q"])) and "iql on d v1" in values["checkpoint"]
    session.close()


def test_a_thin_scene_is_of_a_kind_the_store_holds_least_of(sessions):
    from app.services.coverage import coverage, scene_kind

    session = TeleopSession(sessions, "tess", CONFIG)
    view = session.thin_scene()
    with sessions() as s:
        thinnest = {(t["fold"], t["distractors"]) for t in coverage(s)["thinnest"]}
    assert scene_kind(view.seed, CONFIG) in thinnest and view.message.startswith(f"New scene {view.seed}.")
    session.close()


def test_a_gizmo_walk_stops_at_the_step_after_its_token_is_revoked(sessions):
    """The walk checks the token before every step, against the store: revoked after the
    third step, it records three and stops; not revoked, the same walk goes on to the goal."""
    with sessions.begin() as s:
        token = add_user(s, "walker", "operator")

    def logged_in() -> bool:
        with sessions() as s:
            return authenticate(s, token) is not None

    def revoke_after_three(view) -> None:
        if view.step == 3:
            with sessions.begin() as s:
                revoke_token(s, "walker")

    session = TeleopSession(sessions, "walker", CONFIG)
    session.new_scene(7)
    episode_id = session.start("play").episode_id
    goal = session.env.target + np.array([0.0, 0.0, 0.2])  # many 1 cm steps away
    with pytest.raises(TokenRevoked):
        walk_to(session, goal, lambda: 0.01, revoke_after_three, logged_in)
    assert len(stored(sessions, episode_id)[1]) == 3
    with sessions.begin() as s:
        token = rotate_token(s, "walker")
    view = walk_to(session, goal, lambda: 0.01, lambda view: None, logged_in)
    assert view.step > 10
    session.close()


def test_a_gizmo_dropped_outside_the_workspace_walks_to_its_edge_and_stops(sessions):
    """The gizmo let go below the table: the arm walks to the workspace's floor under it and
    stops there, instead of stepping toward an unreachable goal until the episode runs out."""
    session = TeleopSession(sessions, "walker", CONFIG)
    session.new_scene(7)
    session.start("play")
    goal = session.env.target + np.array([0.0, 0.0, -1.0])
    view = walk_to(session, goal, lambda: 0.05, lambda view: None, lambda: True)
    assert session.env.target[2] == pytest.approx(CONFIG.workspace_low[2])
    assert view.step < 15 and not session.env.done
    session.close()


def test_the_admin_token_file_goes_at_its_first_use_in_the_cockpit_too(sessions, tmp_path):
    with sessions.begin() as s:
        token = ensure_admin(s, tmp_path)
    _, login, _ = cockpit_callbacks(sessions, tmp_path)
    assert (tmp_path / ADMIN_TOKEN_FILE).exists()
    assert login("not-the-token") is None and (tmp_path / ADMIN_TOKEN_FILE).exists()
    assert login(token).role == "admin"
    assert not (tmp_path / ADMIN_TOKEN_FILE).exists()
