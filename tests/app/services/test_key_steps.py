"""The key-step summary's episode set, from a real SQLite store of synthetic episodes: held-out
`vbt` episodes holding all three key events, the first event of each kind, one set for every
compared checkpoint, and a refusal when a checkpoint trained on any of them. The models are
stand-ins whose Q and V read the frame, so every mean is known."""

from __future__ import annotations

import numpy as np
import pytest

from app.db.migrate import open_store
from app.db.models import Checkpoint, Dataset, DatasetEpisode, KeyEvent
from app.services import analysis
from tests.app.db.store_helpers import record_synthetic

ALL_THREE = {"missed_grasp": 1, "recovery_open": 2, "successful_grasp": 4}


class FrameModel:
    """Q = the newest frame's value (seed * 7 + step, as synthetic_obs draws it) plus `offset`;
    V = Q - 1."""

    def __init__(self, offset: float):
        self.offset = offset

    def q(self, observations, actions):
        return observations["wrist"][:, -1, 0, 0, 0].astype(np.float64) + self.offset

    def v(self, observations):
        return self.q(observations, None) - 1.0


@pytest.fixture
def store(tmp_path, monkeypatch):
    """Episodes by name; datasets "d" (train: t1, t2; held out: the rest), "f" (train: t2) and
    "e" (train: a), both of them holding out t1; checkpoints c1, c2 and c3 trained on d, f and e."""
    sessions = open_store(f"sqlite:///{tmp_path / 'vbt.db'}")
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
        checkpoints = [Checkpoint(dataset=dataset, dataset_version=1, algo="iql", preset="small", step=1,
                                  path=f"/runs/{i}") for i, dataset in enumerate(("d", "f", "e"), start=1)]
        session.add_all(checkpoints)
    offsets = {checkpoint.id: 100.0 * i for i, checkpoint in enumerate(checkpoints)}
    monkeypatch.setattr(analysis, "model_of", lambda checkpoint: FrameModel(offsets[checkpoint.id]))
    yield sessions, ids, [c.id for c in checkpoints]
    sessions.kw["bind"].dispose()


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
    seed = {name: i for i, name in enumerate(ids)}  # record_synthetic's seeds, in order
    for summary, offset in zip(summaries, (0.0, 100.0)):
        assert (summary["dataset"], summary["version"], summary["episodes"]) == ("d", 1, 2)
        assert summary["episode_ids"] == [ids["a"], ids["c"]]
        # Q at step t reads the frame at t: seed * 7 + t.
        missed = [seed["a"] * 7 + 1 + offset, seed["c"] * 7 + 0 + offset]
        assert summary["key_steps"]["missed_grasp"]["q"] == {"mean": pytest.approx(np.mean(missed)),
                                                             "se": pytest.approx(np.std(missed, ddof=1) / np.sqrt(2)),
                                                             "n": 2}
        assert summary["key_steps"]["successful_grasp"]["v"]["mean"] == \
            pytest.approx(np.mean([seed["a"] * 7 + 4, seed["c"] * 7 + 5]) + offset - 1.0)
    assert [s["checkpoint_id"] for s in summaries] == [c1, c2]


def test_an_episode_set_a_compared_checkpoint_trained_on_is_refused_naming_it(store):
    sessions, _, (c1, _, c3) = store
    with sessions() as session:
        c1_row, c3_row = session.get(Checkpoint, c1), session.get(Checkpoint, c3)
        with pytest.raises(analysis.TrainingOverlap, match=f"checkpoint {c3} was trained on 1 of the 2"):
            analysis.key_step_comparison(session, [c1_row, c3_row])
        with pytest.raises(analysis.TrainingOverlap, match=f"checkpoint {c1} "):
            analysis.key_step_comparison(session, [c3_row, c1_row])  # e's held out t1 is d's training
        assert analysis.key_step_comparison(session, [c1_row], "d", 1)[0]["episodes"] == 2
