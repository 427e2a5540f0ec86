"""Datasets drawn from the store: equal-size mixtures, versions, label sources, loading."""

from __future__ import annotations

import numpy as np
import pytest
from sqlalchemy import delete, func, select
from sqlalchemy.exc import IntegrityError
from store_helpers import SIM_CONFIG, SIZE, record_synthetic

from app.db.datasets import create_dataset, episode_labels
from app.db.loading import load_dataset, load_episodes, load_transitions
from app.db.models import Dataset, DatasetEpisode, Episode, Frame, Step
from vbt_core.contract import EnvSpec


@pytest.fixture
def stocked(sessions):
    """10 coverage and 10 success episodes of 10 steps; coverage fails, success succeeds;
    the operator claims success on every other coverage episode."""
    for seed in range(10):
        record_synthetic(sessions, "coverage", 10, seed, success=False,
                         operator_success=seed % 2 == 0, terminate=False)
        record_synthetic(sessions, "success", 10, 100 + seed, success=True)
    return sessions


def test_mixture_is_equal_size_by_share_with_stratified_holdout(stocked):
    with stocked.begin() as session:
        dataset = create_dataset(session, "mix", {"coverage": 0.5, "success": 0.5}, 100,
                                 holdout=0.2, seed=1)
        spec, dataset_id = dataset.spec, dataset.id
        splits = dict(session.execute(select(DatasetEpisode.episode_id, DatasetEpisode.split)
                                      .where(DatasetEpisode.dataset_id == dataset_id)).all())
        protocols = dict(session.execute(select(Episode.id, Episode.protocol)).all())
    assert spec["steps_by_protocol"] == {"coverage": 50, "success": 50}
    assert (spec["train_steps"], spec["heldout_steps"]) == (80, 20)
    heldout = [protocols[i] for i, split in splits.items() if split == "heldout"]
    assert sorted(heldout) == ["coverage", "success"]


def test_versions_increase_and_bad_requests_store_nothing(stocked):
    with stocked.begin() as session:
        first = create_dataset(session, "d", {"success": 1.0}, 50).version
        second = create_dataset(session, "d", {"success": 1.0}, 50, seed=2).version
    assert (first, second) == (1, 2)
    for kwargs, field in [({"steps": 500}, "mix"), ({"holdout": 1.5}, "holdout"),
                          ({"name": "bad name"}, "name"), ({"label_source": "votes"}, "label_source")]:
        args = {"name": "d", "mix": {"success": 1.0}, "steps": 50, **kwargs}
        with pytest.raises(ValueError, match=field), stocked.begin() as session:
            create_dataset(session, **args)
    with stocked() as session:
        assert session.scalar(select(func.count()).select_from(Dataset)) == 2


def test_rewards_follow_the_datasets_label_source(stocked):
    with stocked.begin() as session:
        create_dataset(session, "sim", {"coverage": 1.0}, 50, seed=0)
        create_dataset(session, "claims", {"coverage": 1.0}, 50, seed=0, label_source="operator")
    with stocked() as session:
        simulator = load_dataset(session, "sim")
        operator = load_dataset(session, "claims")
        claims = episode_labels(session, operator.episode_ids, "operator")
    assert np.all(simulator.rewards == np.float32(-0.01))  # coverage never succeeds in the sim
    for episode_id in operator.episode_ids:
        final = operator.episode(episode_id)["rewards"][-1]
        assert final == pytest.approx(1.0 if claims[episode_id] else -0.01)
        assert operator.episode(episode_id)["masks"][-1] == 0.0  # truncated: the episode is over all the same
    assert any(claims.values())


def test_loaded_arrays_match_what_was_recorded(stocked):
    with stocked() as session:
        episode_id = session.scalar(select(Episode.id).where(Episode.seed == 103))
        [episode] = load_episodes(session, [episode_id])
    assert episode.wrist.shape == (11, 16, 16, 3) and episode.wrist.dtype == np.uint8
    assert [int(v) for v in episode.wrist[:, 0, 0, 0]] == [103 * 7 % 256 + i for i in range(11)]
    np.testing.assert_allclose(episode.ee_pos[:, 2], 0.01 * np.arange(11), atol=1e-6)
    assert episode.gripper_closed.tolist() == [i % 2 for i in range(11)]
    assert episode.terminated.tolist() == [False] * 9 + [True]
    np.testing.assert_allclose(episode.actions[0], [0.01, -0.01, 0.0, 0.0, 0.0])


def test_a_loaded_dataset_carries_the_contract_it_was_recorded_under(stocked):
    with stocked.begin() as session:
        create_dataset(session, "one", {"success": 1.0}, 50)
    with stocked() as session:
        assert load_dataset(session, "one").spec == EnvSpec(SIZE, SIZE)
        ids = session.scalars(select(Episode.id).order_by(Episode.id).limit(2)).all()
        session.get(Episode, ids[1]).sim_config = {**SIM_CONFIG, "image_height": 32}
        with pytest.raises(ValueError, match="2 different contracts"):
            load_transitions(session, ids, {i: True for i in ids})


def test_deleting_is_explicit_and_never_changes_a_dataset(stocked):
    with stocked.begin() as session:
        dataset = create_dataset(session, "keep", {"success": 1.0}, 10)
        member = dataset.members[0].episode_id
        outsider = session.scalar(select(Episode.id).where(Episode.protocol == "coverage"))
    with pytest.raises(IntegrityError), stocked.begin() as session:
        session.execute(delete(Episode).where(Episode.id == member))
    with stocked.begin() as session:
        session.execute(delete(Episode).where(Episode.id == outsider))
    with stocked() as session:
        assert session.get(Episode, member) is not None
        for model in (Step, Frame):
            assert session.scalar(select(func.count()).select_from(model)
                                  .where(model.episode_id == outsider)) == 0


def test_success_and_vbt_datasets_hold_conforming_successes_only_and_bc_needs_them(sessions, tmp_path):
    from app.services.jobs import train_params

    kept = [record_synthetic(sessions, "vbt", 10, seed) for seed in range(3)]
    record_synthetic(sessions, "vbt", 10, 10, success=False)  # a VBT episode that failed
    unconforming = record_synthetic(sessions, "vbt", 10, 11)
    with sessions.begin() as session:
        session.get(Episode, unconforming).conforms = False  # succeeded without showing a miss
    coverage = [record_synthetic(sessions, "coverage", 10, 20 + seed, success=seed % 2 == 0) for seed in range(2)]
    with sessions.begin() as session:
        vbt = create_dataset(session, "vbt", {"vbt": 1.0}, 30)
        assert sorted(m.episode_id for m in vbt.members) == kept
        with pytest.raises(ValueError, match="only conforming successes"):
            create_dataset(session, "more", {"vbt": 1.0}, 40)
        mixed = create_dataset(session, "mixed", {"vbt": 0.6, "coverage": 0.4}, 50)
        assert set(coverage) <= {m.episode_id for m in mixed.members}, "coverage keeps its failures"
    with sessions() as session:
        assert train_params(session, {"dataset": "vbt", "algo": "bc", "steps": 5})["config"]["algo"] == "bc"
        with pytest.raises(ValueError, match="algo: BC needs a dataset of successes; mixed v1 holds 1 episode"):
            train_params(session, {"dataset": "mixed", "algo": "bc", "steps": 5})
        assert train_params(session, {"dataset": "mixed", "algo": "iql", "steps": 5})["version"] == 1
