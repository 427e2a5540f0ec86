"""The success model in the store: a worker's `success` job trains it on decided majorities,
registers it with a prediction per episode, flags the wrong majorities it is sure of (a
reopen clears the flag), and orders the queue by its certainty without telling a labeler
which way it leans."""

import pytest
from sqlalchemy import select, text

from app.artifacts import artifact_store
from app.auth import add_user
from app.db import votes
from app.db.datasets import episode_labels
from app.db.flags import flag_episode
from app.db.migrate import open_store
from app.db.models import EpisodeFlag, Job, SuccessModel, SuccessPrediction, User
from app.db.success_models import certainty_band, predictions
from app.settings import Settings
from tests.app.labels.success_store import build, serve_order, train
from tests.conftest import new_database


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    folder = tmp_path_factory.mktemp("success")
    sessions = open_store(new_database(folder))
    built = build(sessions)
    built["data_dir"] = folder / "data"
    built["job_id"] = train(sessions, built["data_dir"])
    yield sessions, built
    sessions.kw["bind"].dispose()


def test_the_job_registers_a_model_measured_out_of_fold(trained):
    sessions, built = trained
    with sessions() as session:
        job = session.get(Job, built["job_id"])
        assert job.status == "done", job.error
        model = session.scalar(select(SuccessModel))
        assert model.job_id == job.id and model.trained_on == 48
        assert artifact_store(Settings(data_dir=built["data_dir"])).exists(model.path), "the model's file is in the store"
        rows = session.execute(select(SuccessPrediction.episode_id, SuccessPrediction.out_of_fold)).all()
        assert {e for e, oof in rows if oof} == set(built["decided"])
        assert {e for e, oof in rows if not oof} == set(built["undecided"])
        metrics = model.metrics
        assert metrics["accuracy_vs_simulator"] >= 0.9 and metrics["simulator_compared"] == 48
        assert metrics["majority_vs_simulator"] == pytest.approx(46 / 48)
        assert sum(b["n"] for b in metrics["calibration_vs_simulator"]) == 48
        assert job.metrics[-1]["confident_disagreements"] == metrics["confident_disagreements"]
        assert 2 <= metrics["left_out"] <= 4  # the wrong majorities, left out of the final models' training
        p = predictions(session, built["undecided"])
        assert sum((p[e] > 0.5) == built["truth"][e] for e in built["undecided"]) >= 10
        # a dataset's "triaged" labels: the majority where decided (wrong ones too), else the model's
        triaged = episode_labels(session, list(built["truth"]), "triaged")
        assert set(triaged) == set(built["truth"])
        assert all(triaged[e] == (not built["truth"][e]) for e in built["wrong"])
        assert all(triaged[e] == (p[e] > 0.5) for e in built["undecided"])


def test_wrong_majorities_the_model_is_sure_of_are_flagged_and_a_reopen_clears_them(trained):
    sessions, built = trained
    with sessions() as session:
        flagged = set(session.scalars(select(EpisodeFlag.episode_id).where(EpisodeFlag.name == "model_vs_label")))
        assert set(built["wrong"]) <= flagged and len(flagged) <= 4, flagged
        add_user(session, "admin-r", "admin")
        admin = session.scalar(select(User).where(User.name == "admin-r"))
        votes.reopen(session, built["wrong"][0], admin, "the success model doubts it")
        flag_episode(session, built["wrong"][0])
        names = {f.name for f in session.scalars(select(EpisodeFlag).where(EpisodeFlag.episode_id == built["wrong"][0]))}
        assert "model_vs_label" not in names
        session.rollback()


def test_the_queue_serves_the_least_sure_first_and_not_which_way_the_model_leans(trained):
    sessions, built = trained
    with sessions() as session:
        add_user(session, "fresh", "labeler")
        session.commit()
        p = predictions(session)
    order = serve_order(sessions, "fresh")
    assert sorted(order) == sorted(built["undecided"])
    bands = [certainty_band(p[e]) for e in order]
    assert bands == sorted(bands), "least sure first"
    random_order = serve_order(sessions, "fresh", uncertainty_first=False)
    assert sorted(random_order) == sorted(order)
    with sessions() as session:  # the model leaning the other way on every episode: the same order
        session.execute(text("UPDATE success_predictions SET p_success = 1 - p_success"))
        session.commit()
    try:
        assert serve_order(sessions, "fresh") == order
    finally:
        with sessions() as session:
            session.execute(text("UPDATE success_predictions SET p_success = 1 - p_success"))
            session.commit()
