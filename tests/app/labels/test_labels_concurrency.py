"""Many labelers voting at once against a real `vbt serve` (threads released together): no
episode ever gets a fourth vote, no accepted vote is lost, and no change lands after the
decision. On both stores: PostgreSQL's writers really do race (SQLite serialises them)."""

import threading
from collections import Counter
from concurrent.futures import ThreadPoolExecutor

import pytest

from tests.conftest import start_server

LABELERS = 9
EPISODES = 4


@pytest.fixture(scope="module")
def live_server(tmp_path_factory):
    server = start_server(tmp_path_factory.mktemp("serve"), "--no-worker")
    yield server
    server.stop()


@pytest.fixture(scope="module")
def tokens(live_server):
    return [live_server.add_user(f"c{i}", "labeler") for i in range(LABELERS)]


def all_at_once(live_server, calls):
    """Run (method, path, token, body) calls from one thread each, released by a barrier."""
    barrier = threading.Barrier(len(calls))

    def run(call):
        barrier.wait()
        return live_server.request(*call)

    with ThreadPoolExecutor(len(calls)) as pool:
        return list(pool.map(run, calls))


def votes(store, episode_id):
    return store.rows("SELECT u.name, v.slot, v.success FROM votes v JOIN users u ON u.id = v.labeler_id "
                      "WHERE v.episode_id = :e ORDER BY v.slot", e=episode_id)


def served(live_server, store, episode_id, voters) -> str:
    """The episode's item key, once each of `voters` has been served it (a lease each)."""
    key = store.key(episode_id)
    for token in voters:
        assert live_server.serve_label(token, key)
    return key


def test_many_labelers_on_the_same_episodes(live_server, store, tokens):
    ids = [store.record() for _ in range(EPISODES)]
    keys = [served(live_server, store, e, tokens) for e in ids]
    calls = [("POST", f"/api/labels/{k}/vote", token, {"success": i % 2 == 0})
             for k in keys for i, token in enumerate(tokens)]
    results = all_at_once(live_server, calls)
    assert Counter(status for status, _ in results) == {201: 3 * EPISODES, 404: (LABELERS - 3) * EPISODES}
    for episode_id, key in zip(ids, keys):
        accepted = {f"c{tokens.index(token)}": body["success"]
                    for (_, path, token, body), (status, _) in zip(calls, results)
                    if status == 201 and path == f"/api/labels/{key}/vote"}
        stored = votes(store, episode_id)
        assert {name: bool(success) for name, _, success in stored} == accepted, "no vote lost, none extra"
        assert [slot for _, slot, _ in stored] == [1, 2, 3]
        assert store.scalar("SELECT num_votes FROM label_requests WHERE episode_id = :e", e=episode_id) == 3
        assert store.scalar("SELECT count(*) FROM vote_events WHERE episode_id = :e", e=episode_id) == 3


def test_one_labeler_posting_twice_at_once_counts_once(live_server, store, tokens):
    episode_id = store.record()
    call = ("POST", f"/api/labels/{served(live_server, store, episode_id, tokens[:1])}/vote", tokens[0], {"success": True})
    results = all_at_once(live_server, [call] * 6)
    assert sorted(status for status, _ in results) == [201] + [404] * 5
    assert len(votes(store, episode_id)) == 1


def test_a_change_racing_the_deciding_votes_lands_before_or_not_at_all(live_server, store, tokens):
    for _ in range(4):
        episode_id = store.record()
        path = f"/api/labels/{served(live_server, store, episode_id, tokens[:3])}/vote"
        assert live_server.request("POST", path, tokens[0], {"success": True})[0] == 201
        results = all_at_once(live_server, [("PUT", path, tokens[0], {"success": False}),
                                            ("POST", path, tokens[1], {"success": True}),
                                            ("POST", path, tokens[2], {"success": True})])
        (changed, _), *cast = results
        assert [status for status, _ in cast] == [201, 201]
        assert changed in (200, 404)
        mine = next(bool(s) for name, _, s in votes(store, episode_id) if name == "c0")
        assert mine is (changed != 200), "a 200 change is stored; a refused one changed nothing"
        actions = [a for (a,) in store.rows("SELECT action FROM vote_events WHERE episode_id = :e", e=episode_id)]
        assert actions.count("changed") == (changed == 200)
