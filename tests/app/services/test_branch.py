"""Branching from a stored step, on a real SQLite store of a scripted VBT episode: the restored
step steps on to the stored next observation exactly, the Q grid's cell at the stored action
is the Q the value views serve, and the Monte Carlo value is the same for the same seed."""

from __future__ import annotations

import numpy as np
import pytest

from app.db.loading import load_episodes
from app.db.migrate import open_store
from app.db.models import Checkpoint, Dataset, DatasetEpisode
from app.services import analysis, branch
from app.services.collection import collect_scripted
from app.services.training import train_config, train_on_dataset
from tests.app.worker.seed import TINY_NET
from tests.conftest import new_database
from vbt_core.sim import ShirtGraspEnv, SimConfig


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """Two scripted VBT episodes (16 px cameras), a dataset training on the first, and a tiny
    IQL checkpoint trained on it."""
    tmp_path = tmp_path_factory.mktemp("branch")
    sessions = open_store(new_database(tmp_path))
    env = ShirtGraspEnv(SimConfig(image_height=16, image_width=16))
    (first, _), (second, result) = collect_scripted(sessions, env, "vbt", range(2))
    env.close()
    with sessions.begin() as session:
        session.add(Dataset(name="d", version=1, label_source="simulator", spec={}, members=[
            DatasetEpisode(episode_id=first, split="train"), DatasetEpisode(episode_id=second, split="heldout")]))
    config = train_config({"algo": "iql", "steps": 2, "batch_size": 4, "net": TINY_NET})
    checkpoint = train_on_dataset(sessions, tmp_path, "d", config).id
    yield sessions, second, result, checkpoint
    sessions.kw["bind"].dispose()


def test_a_restored_stored_step_steps_on_to_the_stored_next_observation_exactly(store):
    sessions, episode_id, _, _ = store
    with sessions() as session:
        [stored] = load_episodes(session, [episode_id])
        actions = branch.stored_actions(session, episode_id)
        env, stand = branch.restored_env(session, episode_id, 0)
        try:
            for step in (0, 5, len(actions) // 2, len(actions) - 2):
                env.close()
                env, stand = branch.restored_env(session, episode_id, step)
                observed = stand()
                assert np.array_equal(observed["wrist"], stored.wrist[step]), step
                assert observed["gripper_closed"] == stored.gripper_closed[step]
                obs = env.step(actions[step])[0]
                for camera in ("wrist", "overhead"):
                    assert np.array_equal(obs[camera], getattr(stored, camera)[step + 1]), (step, camera)
                assert np.array_equal(obs["ee_pos"], stored.ee_pos[step + 1])
        finally:
            env.close()
        with pytest.raises(ValueError, match=f"step: expected 0..{len(actions) - 1}"):
            branch.restored_env(session, episode_id, len(actions))


def test_the_q_grid_holds_the_stored_action_whose_cell_is_the_served_q(store):
    sessions, episode_id, result, checkpoint_id = store
    miss = next(e.step for e in result.key_events if e.kind == "missed_grasp")
    with sessions() as session:
        checkpoint = session.get(Checkpoint, checkpoint_id)
        grid = branch.q_grid(session, checkpoint, episode_id, miss)
        served = analysis.episode_values(session, checkpoint, episode_id)["q"][miss]
    stored = grid["stored"]
    assert stored["gripper"] == 1.0  # the close
    cell = grid["q_closed"][grid["dy"].index(stored["dy"])][grid["dx"].index(stored["dx"])]
    assert cell == stored["q"] == pytest.approx(served, abs=1e-5)
    assert len(grid["dx"]) >= branch.GRID and len(grid["q_open"]) == len(grid["dy"])
    assert grid["q_open"] != grid["q_closed"]


def test_the_monte_carlo_value_is_reproducible_by_seed(store):
    sessions, episode_id, _, checkpoint_id = store
    with sessions() as session:
        checkpoint = session.get(Checkpoint, checkpoint_id)
        seen = []
        first = branch.monte_carlo(session, checkpoint, episode_id, 3, rollouts=2, seed=7,
                                   on_rollout=lambda r, row: seen.append(row))
        again = branch.monte_carlo(session, checkpoint, episode_id, 3, rollouts=2, seed=7)
        chosen = branch.monte_carlo(session, checkpoint, episode_id, 3, rollouts=1, seed=7,
                                    action={"dx": 0.0, "dy": 0.0, "dz": 0.05, "gripper": 0, "terminate": 1})
    assert first["returns"] == again["returns"] and len(first["returns"]) == 2
    assert [row["return"] for row in seen] == first["returns"]
    assert first["mean_return"] == pytest.approx(np.mean(first["returns"]))
    assert -1.0 <= min(first["returns"]) and max(first["returns"]) <= 1.0
    # Terminating at once ends the episode there: a failure's one -0.01.
    assert chosen["returns"] == [pytest.approx(-0.01)] and chosen["successes"] == 0
