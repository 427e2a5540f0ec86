"""The key-step summary's episode set, from a real SQLite store of synthetic episodes: held-out
`vbt` episodes holding all three key events, the first event of each kind, one set for every
compared checkpoint, and a refusal when a checkpoint trained on any of them. The checkpoints
are tiny real IQL runs on the datasets' train splits; the expected means are read off each
model's own Q and V curves at the first event steps."""

from __future__ import annotations

import numpy as np
import pytest

from app.db.loading import load_transitions
from app.db.migrate import open_store
from app.db.models import Checkpoint, Dataset, DatasetEpisode, KeyEvent
from app.services import analysis
from app.services.training import train_config, train_on_dataset
from tests.app.db.store_helpers import record_synthetic
from tests.app.worker.seed import TINY_NET
from tests.conftest import new_database
from vbt_core.learn import load_model
from vbt_core.learn.analysis import batch_values

ALL_THREE = {"missed_grasp": 1, "recovery_open": 2, "successful_grasp": 4}


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """Episodes by name; datasets "d" (train: t1, t2; held out: the rest), "f" (train: t2) and
    "e" (train: a), both of them holding out t1; checkpoints c1, c2 and c3 trained on d, f and e."""
    tmp_path = tmp_path_factory.mktemp("key-steps")
    sessions = open_store(new_database(tmp_path))
    events = {"a": [(3, "missed_grasp"), (1, "missed_grasp"), (2, "recovery_open"), (5, "recovery_open"),
                    (4, "successful_grasp"), (0, "release")],
              "b": [(1, "missed_grasp"), (4, "successful_grasp")],  # no recovery
              "coverage": [(step, kind) for kind, step in ALL_THREE.items()],
              "c": [(step, kind) for kind, step in {"missed_grasp": 0, "recovery_open": 3,
                                                    "successful_grasp": 5}.items()],
              "t1": [(step, kind) for kind, step in ALL_THREE.items()],
              "t2": [(step, kind) for kind, step in ALL_THREE.items()]}
    ids = {name: record_synthetic(sessions, "coverage" if name == "coverage" else "vbt", num_steps=6, seed=seed)
           for seed, name in enumerate(events)}
    with sessions.begin() as session:
        session.add_all(KeyEvent(episode_id=ids[name], step=step, kind=kind)
                        for name, happened in events.items() for step, kind in happened)
        for dataset, train in (("d", ["t1", "t2"]), ("f", ["t2"]), ("e", ["a"])):
            held_out = [n for n in ids if n not in ("t1", "t2")] if dataset == "d" else ["t1"]
            session.add(Dataset(name=dataset, version=1, label_source="simulator", spec={}, members=[
                *(DatasetEpisode(episode_id=ids[n], split="train") for n in train),
                *(DatasetEpisode(episode_id=ids[n], split="heldout") for n in held_out)]))
    config = train_config({"algo": "iql", "steps": 2, "batch_size": 4, "net": TINY_NET})
    checkpoints = [train_on_dataset(sessions, tmp_path, dataset, config).id for dataset in ("d", "f", "e")]
    yield sessions, ids, checkpoints
    sessions.kw["bind"].dispose()


def curves(sessions, checkpoint_id: int, episode_id: int):
    """The checkpoint's model's Q and V over one stored episode."""
    with sessions() as session:
        row = session.get(Checkpoint, checkpoint_id)
        data = load_transitions(session, [episode_id], {episode_id: True})
        return batch_values(load_model(row.path, row.step), data.episode(episode_id))


def test_held_out_vbt_episodes_with_all_three_events_give_their_first_of_each_kind(store):
    sessions, ids, _ = store
    with sessions() as session:
        dataset = session.query(Dataset).filter_by(name="d").one()
        found = analysis.key_step_episodes(session, dataset)
    assert found == {ids["a"]: {"missed_grasp": 1, "recovery_open": 2, "successful_grasp": 4},
                     ids["c"]: {"missed_grasp": 0, "recovery_open": 3, "successful_grasp": 5}}


def test_compared_checkpoints_share_one_episode_set_the_first_ones_by_default(store):
    sessions, ids, (c1, c2, _) = store
    with sessions() as session:
        summaries = analysis.key_step_comparison(session, [session.get(Checkpoint, c) for c in (c1, c2)])
    first = {ids["a"]: {"missed_grasp": 1, "recovery_open": 2, "successful_grasp": 4},
             ids["c"]: {"missed_grasp": 0, "recovery_open": 3, "successful_grasp": 5}}
    for summary, checkpoint in zip(summaries, (c1, c2)):
        assert (summary["dataset"], summary["version"], summary["episodes"]) == ("d", 1, 2)
        assert summary["episode_ids"] == [ids["a"], ids["c"]]
        values = {e: curves(sessions, checkpoint, e) for e in first}
        for kind in ALL_THREE:
            for head, index in (("q", 0), ("v", 1)):
                at = [values[e][index][steps[kind]] for e, steps in first.items()]
                assert summary["key_steps"][kind][head] == {
                    "mean": pytest.approx(np.mean(at), rel=1e-5),
                    "se": pytest.approx(np.std(at, ddof=1) / np.sqrt(2), rel=1e-4), "n": 2}, (kind, head)
            gaps = [values[e][0][steps[kind]] - values[e][1][steps[kind]] for e, steps in first.items()]
            assert summary["key_steps"][kind]["gap"]["mean"] == pytest.approx(np.mean(gaps), rel=1e-4, abs=1e-6)
    assert [s["checkpoint_id"] for s in summaries] == [c1, c2]
    assert summaries[0]["key_steps"] != summaries[1]["key_steps"], "each checkpoint's own values"


def test_an_episode_set_a_compared_checkpoint_trained_on_is_refused_naming_it(store):
    sessions, _, (c1, _, c3) = store
    with sessions() as session:
        c1_row, c3_row = session.get(Checkpoint, c1), session.get(Checkpoint, c3)
        with pytest.raises(analysis.TrainingOverlap, match=f"checkpoint {c3} was trained on 1 of the 2"):
            analysis.key_step_comparison(session, [c1_row, c3_row])
        with pytest.raises(analysis.TrainingOverlap, match=f"checkpoint {c1} "):
            analysis.key_step_comparison(session, [c3_row, c1_row])  # e's held out t1 is d's training
        assert analysis.key_step_comparison(session, [c1_row], "d", 1)[0]["episodes"] == 2


def test_histograms_read_every_transition_a_chunk_at_a_time_and_keep_the_result(store, monkeypatch):
    sessions, ids, (c1, _, _) = store
    monkeypatch.setattr(analysis, "CHUNK_EPISODES", 2)
    monkeypatch.setattr(analysis, "_results", type(analysis._results)())
    with sessions() as session:
        row = session.get(Checkpoint, c1)
        q = analysis.split_q_values(session, row)
        d = session.query(Dataset).filter_by(name="d").one()
        held_out = [e.episode_id for e in session.query(DatasetEpisode).filter_by(dataset_id=d.id, split="heldout")]
    whole = np.concatenate([curves(sessions, c1, e)[0] for e in sorted(held_out)])
    assert len(q["heldout"]) == 6 * len(held_out) == len(whole) and len(q["train"]) == 12, "every transition"
    np.testing.assert_allclose(np.sort(q["heldout"]), np.sort(whole), rtol=1e-5)
    with sessions() as session:
        assert analysis.split_q_values(session, session.get(Checkpoint, c1)) is q, "kept for the next request"


def hand_returns(rewards: list[float], gamma: float) -> list[float]:
    """G_t = sum over k >= t of gamma^(k - t) r_k, written out."""
    return [sum(gamma ** (k - t) * rewards[k] for k in range(t, len(rewards))) for t in range(len(rewards))]


@pytest.mark.parametrize("algo", ["iql", "awac"])
def test_calibration_sets_q_against_hand_computed_returns_on_the_held_out_episodes(store, tmp_path, algo):
    sessions, ids, (c1, _, _) = store
    if algo == "awac":
        config = train_config({"algo": "awac", "steps": 2, "batch_size": 4, "net": TINY_NET})
        c1 = train_on_dataset(sessions, tmp_path, "d", config).id
    with sessions() as session:
        row = session.get(Checkpoint, c1)
        result = analysis.checkpoint_calibration(session, row, bins=4)
        values = analysis.episode_values(session, row, ids["a"])
    # Every synthetic episode is a 6-step success: -0.01 a step, +1 on the last.
    g = hand_returns([-0.01] * 5 + [1.0], 0.99)
    assert values["g"] == pytest.approx(g) and values["gamma"] == 0.99
    held_out = [ids[n] for n in ("a", "b", "coverage", "c")]
    q = {e: curves(sessions, c1, e)[0] for e in held_out}
    errors = np.concatenate([q[e] - g for e in held_out])
    assert result["episodes"] == 4 and result["overall"]["n"] == 24
    assert result["overall"]["mean_q_minus_g"] == pytest.approx(errors.mean(), abs=1e-5)
    assert result["overall"]["mean_abs_q_minus_g"] == pytest.approx(np.abs(errors).mean(), abs=1e-5)
    # At each kind, the episodes that hold it: a recovery in a, coverage and c (b has none).
    recovery = [q[ids["a"]][2] - g[2], q[ids["coverage"]][2] - g[2], q[ids["c"]][3] - g[3]]
    assert result["key_steps"]["recovery_open"]["n"] == 3
    assert result["key_steps"]["recovery_open"]["mean_q_minus_g"] == pytest.approx(np.mean(recovery), abs=1e-5)
    assert result["key_steps"]["missed_grasp"]["n"] == 4
    bins = result["bins"]
    assert sum(bins["count"]) == 24 and bins["edges"][0] == pytest.approx(min(g))
    assert bins["count"][-1] == 8 and bins["mean_g"][-1] == pytest.approx((g[4] + g[5]) / 2)  # the top quarter of G
    with sessions() as session, pytest.raises(analysis.TrainingOverlap):
        analysis.checkpoint_calibration(session, session.get(Checkpoint, c1), "f")  # f holds out d's t1
