"""Labels in a real SQLite store: the majority and Fleiss' kappa, the schema's own guards (a
fourth vote or a second vote by one labeler cannot be stored even by hand), rewards that follow
the majority label source, and the labeling migration going down and up again."""

import itertools

import numpy as np
import pytest
from label_helpers import record
from sqlalchemy import inspect, insert, select
from sqlalchemy.exc import IntegrityError

from app.auth import add_user
from app.db import label_quality, label_queue, queries, votes
from app.db.datasets import create_dataset, episode_labels
from app.db.engine import make_engine
from app.db.loading import load_dataset
from app.db.migrate import current_revision, downgrade_database, head_revision, open_store, upgrade_database
from app.db.models import User, Vote
from tests.conftest import new_database

LABEL_TABLES = {"label_requests", "votes", "vote_events"}


@pytest.fixture
def sessions(store_url):
    factory = open_store(store_url)
    yield factory
    factory.kw["bind"].dispose()


@pytest.fixture
def labelers(sessions):
    with sessions.begin() as session:
        for name in ("a", "b", "c", "d"):
            add_user(session, name, "labeler")
    with sessions() as session:
        return {u.name: u for u in session.scalars(select(User).where(User.role == "labeler"))}


def cast(sessions, episode_id, labeler, success):
    with sessions.begin() as session:
        votes.cast_vote(session, episode_id, labeler, success)


def queued(sessions, **kwargs) -> int:
    episode_id, _ = record(sessions, **kwargs)
    with sessions.begin() as session:
        label_queue.enqueue(session, [episode_id])
    return episode_id


@pytest.mark.parametrize("ballots", list(itertools.product([True, False], repeat=3)))
def test_majority_of_every_pattern(ballots):
    assert votes.majority(list(ballots)) is (sum(ballots) >= 2)
    assert votes.majority(list(ballots[:2])) is None


def test_fleiss_kappa_by_hand():
    # P_i = 1, 1, 1/3, 1/3 -> P = 2/3; p(success) = 1/2 -> Pe = 1/2; kappa = (2/3 - 1/2) / (1/2).
    assert label_quality.fleiss_kappa([3, 0, 2, 1]) == pytest.approx(1 / 3)
    assert label_quality.fleiss_kappa([3, 0, 0, 3]) == pytest.approx(1.0)
    assert label_quality.fleiss_kappa([2, 1]) == pytest.approx(-1 / 3)  # every episode split: worse than chance
    assert label_quality.fleiss_kappa([2]) == pytest.approx(-0.5)  # P = 1/3, Pe = 5/9
    assert label_quality.fleiss_kappa([3, 3]) is None and label_quality.fleiss_kappa([]) is None


def test_the_schema_refuses_a_fourth_or_a_second_vote(sessions, labelers):
    episode_id = queued(sessions)
    for name in ("a", "b", "c"):
        cast(sessions, episode_id, labelers[name], True)
    row = {"episode_id": episode_id, "success": True}
    for extra in ({"labeler_id": labelers["d"].id, "slot": 4}, {"labeler_id": labelers["d"].id, "slot": 3},
                  {"labeler_id": labelers["a"].id, "slot": 1}):
        with pytest.raises(IntegrityError), sessions.begin() as session:
            session.execute(insert(Vote), [{**row, **extra}])
    with pytest.raises(votes.Refused, match="3 votes"):
        cast(sessions, episode_id, labelers["d"], True)


def test_rewards_follow_the_majority_label(sessions, labelers):
    """The simulator says success for all four; the labelers say failure for the first two
    (2-1 and 3-0) and success for the third; the fourth is undecided, so not usable. Coverage
    keeps its failures (a VBT dataset would take only the successes)."""
    ids = [queued(sessions, protocol="coverage", success=True, num_steps=5) for _ in range(4)]
    for episode_id, ballots in zip(ids, [(True, False, False), (False, False, False), (True, True, False), (True,)]):
        for name, success in zip("abc", ballots):
            cast(sessions, episode_id, labelers[name], success)
    with sessions.begin() as session:
        assert episode_labels(session, ids, "majority") == {ids[0]: False, ids[1]: False, ids[2]: True}
        dataset = create_dataset(session, "majority", {"coverage": 1.0}, 15, label_source="majority")
        assert sorted(m.episode_id for m in dataset.members) == ids[:3]
        with pytest.raises(ValueError, match="majority label"):
            create_dataset(session, "too-big", {"coverage": 1.0}, 20, label_source="majority")
    with sessions() as session:
        data = load_dataset(session, "majority")
        simulator = episode_labels(session, ids, "simulator")
    finals = {i: float(data.episode(i)["rewards"][-1]) for i in data.episode_ids}
    assert finals == pytest.approx({ids[0]: -0.01, ids[1]: -0.01, ids[2]: 1.0})
    assert all(simulator[i] for i in ids), "the ground truth said otherwise: rewards follow the chosen source"
    assert np.all(data.episode(ids[0])["rewards"][:-1] == np.float32(-0.01))
    with pytest.raises(votes.Refused, match="majority v1"), sessions.begin() as session:
        votes.reopen(session, ids[0], labelers["a"], "a dataset relies on it")


def test_the_label_filter_follows_the_majority_rule(sessions, labelers):
    """Every pattern of three votes, two votes and none: the episode lists' label filter (SQL)
    and the label source (majority_labels) split them as votes.majority does."""
    patterns = [*itertools.product([True, False], repeat=3), (True, True), ()]
    ids = [queued(sessions, protocol="coverage", success=True, num_steps=2) for _ in patterns]
    for episode_id, ballots in zip(ids, patterns):
        for name, success in zip("abc", ballots):
            cast(sessions, episode_id, labelers[name], success)
    expected = {"success": [], "failure": [], "undecided": []}
    for episode_id, ballots in zip(ids, patterns):
        label = votes.majority(list(ballots))
        expected["undecided" if label is None else "success" if label else "failure"].append(episode_id)
    with sessions() as session:
        for label, episodes in expected.items():
            listed = queries.list_episodes(session, where=queries.EpisodeFilter(label=label, statuses=None))
            assert [e.id for e in listed] == episodes, label
        assert votes.majority_labels(session, ids) == {i: label == "success" for label in ("success", "failure")
                                                        for i in expected[label]}


def test_labeling_migration_goes_down_and_up_again(tmp_path):
    url = new_database(tmp_path / "fresh")

    def tables():
        engine = make_engine(url)
        try:
            return set(inspect(engine).get_table_names())
        finally:
            engine.dispose()

    upgrade_database(url)
    assert current_revision(url) == head_revision() and LABEL_TABLES <= tables()
    downgrade_database(url, "0001")
    assert current_revision(url) == "0001"
    assert not LABEL_TABLES & tables() and {"episodes", "users", "frames"} <= tables()
    upgrade_database(url)
    assert current_revision(url) == head_revision() and LABEL_TABLES <= tables()
