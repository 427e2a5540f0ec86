"""The trash in a real store (the suite's, tests/conftest.py): a
trashed episode leaves the labeling queue and new datasets, built datasets keep it, restore
brings it back, only `empty` deletes (never what a dataset holds), and each move is audited."""

import pytest
from label_helpers import record
from sqlalchemy import func, select

from app.auth import add_user
from app.db import audit, label_queue, trash
from app.db.datasets import create_dataset, usable_summaries
from app.db.migrate import open_store
from app.db.models import Dataset, Episode, Frame, KeyEvent, Step, User


@pytest.fixture
def sessions(store_url):
    factory = open_store(store_url)
    yield factory
    factory.kw["bind"].dispose()


def served(sessions, labeler: str) -> set[int]:
    """Every episode the labeler's queue would serve them now."""
    seen: set[int] = set()
    with sessions() as session:
        user = session.scalar(select(User).where(User.name == labeler))
        label_queue.enqueue(session)
        skip: list[str] = []
        while (request := label_queue.next_request(session, user, skip)) is not None:
            seen.add(request.episode_id)
            skip.append(request.key)
        session.commit()
    return seen


def count(session, table, episode_ids) -> int:
    return session.scalar(select(func.count()).select_from(table).where(table.episode_id.in_(episode_ids)))


def test_trash_keeps_episodes_out_of_the_queue_and_new_datasets(sessions):
    with sessions.begin() as session:
        add_user(session, "lab", "labeler")
        add_user(session, "cur", "researcher")
    with sessions() as session:
        curator = session.scalar(select(User).where(User.name == "cur"))
    ids = [record(sessions, num_steps=6)[0] for _ in range(4)]
    with sessions.begin() as session:
        built = create_dataset(session, "before", {"vbt": 1.0}, steps=24).id
    with sessions.begin() as session:
        trash.trash(session, ids[0], curator, "blurry overhead camera")
        trash.trash(session, ids[1], None, "operator slipped")
    assert served(sessions, "lab") == set(ids[2:])
    with sessions() as session:
        assert {s.id for s in usable_summaries(session, ["vbt"], "simulator")} == set(ids[2:])
        with pytest.raises(ValueError, match="mix"):
            create_dataset(session, "after", {"vbt": 1.0}, steps=24)  # 12 usable steps are left
        assert {m.episode_id for m in session.get(Dataset, built).members} == set(ids), "built datasets keep theirs"

    for bad, error in [(lambda s: trash.trash(s, ids[0], None, "again"), ValueError),
                       (lambda s: trash.trash(s, ids[2], None, "  "), ValueError),
                       (lambda s: trash.restore(s, ids[2], None), ValueError),
                       (lambda s: trash.trash(s, 10**6, None, "gone"), LookupError)]:
        with sessions() as session, pytest.raises(error):
            bad(session)
    with sessions.begin() as session:
        trash.restore(session, ids[1], curator)
    assert served(sessions, "lab") == set(ids[1:])

    with sessions.begin() as session:
        trash.trash(session, ids[1], None, "really slipped")
        assert trash.empty(session, curator) == ([], [ids[0], ids[1]]), "the dataset built before holds both"
    with sessions.begin() as session:
        session.delete(session.get(Dataset, built))
    with sessions.begin() as session:
        assert trash.empty(session, None) == ([ids[0], ids[1]], [])
    with sessions() as session:
        assert session.scalar(select(func.count()).select_from(Episode).where(Episode.id.in_(ids[:2]))) == 0
        assert [count(session, t, ids[:2]) for t in (Step, Frame, KeyEvent)] == [0, 0, 0]
        assert count(session, Step, ids[2:3]) == 6, "the others keep every step"
        trail = [(e.actor.name if e.actor else None, e.action, e.target, e.detail)
                 for e in audit.events(session, limit=6)]
    assert trail == [
        (None, "trash_emptied", "2 episode(s)", {"episodes": ids[:2], "kept": []}),
        (None, "episode_trashed", f"episode {ids[1]}", {"reason": "really slipped"}),
        ("cur", "episode_restored", f"episode {ids[1]}", None),
        (None, "episode_trashed", f"episode {ids[1]}", {"reason": "operator slipped"}),
        ("cur", "episode_trashed", f"episode {ids[0]}", {"reason": "blurry overhead camera"}),
        (None, "user_created", "cur", {"role": "researcher"}),
    ], "nothing for the refusals, nor for an empty that deleted nothing"


def test_an_item_served_then_trashed_can_no_longer_be_seen_or_voted_on(sessions):
    with sessions.begin() as session:
        add_user(session, "lab", "labeler")
    episode_id, _ = record(sessions, num_steps=3)
    with sessions.begin() as session:
        user = session.scalar(select(User).where(User.name == "lab"))
        label_queue.enqueue(session)
        key = label_queue.next_request(session, user).key
        assert label_queue.leased(session, key, user) is not None
        assert label_queue.queued_frame_png(session, key, "wrist", 0, 16, user) is not None
    with sessions.begin() as session:
        trash.trash(session, episode_id, None, "fogged")
    with sessions() as session:
        user = session.scalar(select(User).where(User.name == "lab"))
        assert label_queue.leased(session, key, user) is None, "a vote checks the lease: none for a trashed item"
        assert label_queue.queued_frame_png(session, key, "wrist", 0, 16, user) is None
