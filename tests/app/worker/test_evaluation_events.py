"""Evaluation rollouts store key events as collection does: the scripted VBT operator's play,
run through the episode loop under the evaluation protocol (as the evaluation service runs a
policy), leaves the events scripted collection stores for the same scene."""

from sqlalchemy import select

from app.services.collection import collect_scripted
from app.db.migrate import open_store
from app.db.models import KeyEvent
from app.db.recorder import EpisodeRecorder
from app.services.evaluation import EVALUATOR
from tests.conftest import new_database
from vbt_core.protocols import EVALUATION_PROTOCOL
from vbt_core.protocols.runner import EpisodeRunner
from vbt_core.protocols.scripted import ScriptedOperator
from vbt_core.sim import ShirtGraspEnv, SimConfig

SEED = 3


def stored_events(sessions, episode_id):
    with sessions() as session:
        return [(e.step, e.kind) for e in session.scalars(
            select(KeyEvent).where(KeyEvent.episode_id == episode_id).order_by(KeyEvent.step))]


def test_evaluation_rollouts_store_the_key_events_of_their_gripper_toggles(tmp_path):
    config = SimConfig(image_height=32, image_width=32)
    collected = open_store(new_database(tmp_path / "collected"))
    env = ShirtGraspEnv(config)
    [(collected_id, result)] = list(collect_scripted(collected, env, "vbt", range(SEED, SEED + 1)))

    evaluated = open_store(new_database(tmp_path / "evaluated"))
    recorder = EpisodeRecorder(evaluated, EVALUATOR)
    played = EpisodeRunner(env, sink=recorder).run(EVALUATION_PROTOCOL, SEED, ScriptedOperator(SEED).source("vbt", env))
    evaluated_id = recorder.episode_id
    recorder.complete(played)
    env.close()

    want = stored_events(collected, collected_id)
    assert {kind for _, kind in want} >= {"missed_grasp", "recovery_open", "successful_grasp"}
    assert stored_events(evaluated, evaluated_id) == want == [(e.step, e.kind) for e in result.key_events]
