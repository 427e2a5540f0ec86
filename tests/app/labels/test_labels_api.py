"""The labeling rules through a real `vbt serve`: majority for every 3-vote pattern, 403 / 422,
changes only before the decision (each kept in the audit trail), reopen by an admin, and
blinding: labeler endpoints never say how an episode was made, which episode it is, or what its
ground truth is; voters reach only the items the queue served them, and every refusal they meet
is the same 404."""

import itertools
import json
import re

import pytest
from label_helpers import frame_value, get_png, png_size, png_value

from app.db.label_quality import fleiss_kappa
from app.db.label_queue import RECENT_FRAMES
from tests.conftest import start_server

PATTERNS = list(itertools.product([True, False], repeat=3))


@pytest.fixture(scope="module")
def live_server(tmp_path_factory):
    """A server whose operators may vote (on others' episodes): the rules for them are tested here."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("VBT_OPERATORS_VOTE", "true")
        server = start_server(tmp_path_factory.mktemp("labels"))
    yield server
    server.stop()


@pytest.fixture(scope="module")
def people(live_server):
    names = {"l1": "labeler", "l2": "labeler", "l3": "labeler", "l4": "labeler", "res": "researcher",
             "op-own": "operator"}
    return {name: live_server.add_user(name, role) for name, role in names.items()}


def vote(live_server, store, token, episode_id, success, method="POST"):
    """A vote on the episode's item, which a POST first asks the voter's queue to serve."""
    key = store.key(episode_id)
    if method == "POST":
        live_server.serve_label(token, key)
    return live_server.vote(token, key, success, method)


def refused(answer) -> bool:
    """The one refusal a voter meets, whatever the reason."""
    status, body = answer
    return status == 404 and body["detail"].startswith("label item: not open to you")


def label(live_server, people, episode_id):
    status, body = live_server.request("GET", f"/api/episodes/{episode_id}/label", people["res"])
    assert status == 200, body
    return body


def test_majority_for_every_three_vote_pattern(live_server, store, people):
    episodes = [store.record() for _ in PATTERNS]
    for episode_id, pattern in zip(episodes, PATTERNS):
        for i, (labeler, success) in enumerate(zip(("l1", "l2", "l3"), pattern)):
            assert vote(live_server, store, people[labeler], episode_id, success)[0] == 201
            got = label(live_server, people, episode_id)
            decided = i == 2
            assert got["decided"] is decided and got["votes"] == i + 1
            assert got["success"] is (sum(pattern) >= 2 if decided else None)
        assert label(live_server, people, episode_id)["success_votes"] == sum(pattern)


def test_second_vote_own_episode_and_bad_bodies(live_server, store, people):
    episode_id = store.record()
    own = store.record(operator="op-own")
    assert vote(live_server, store, people["l1"], episode_id, True)[0] == 201
    assert refused(vote(live_server, store, people["l1"], episode_id, False)), "one vote; PUT changes it"
    assert refused(vote(live_server, store, people["op-own"], own, True)), "never served one's own episode"
    assert vote(live_server, store, people["op-own"], episode_id, True)[0] == 201, "operators vote on others' episodes"
    assert vote(live_server, store, people["res"], episode_id, True)[0] == 403, "researchers are not blinded"
    status, body = vote(live_server, store, live_server.admin_token, episode_id, True)
    assert status == 403 and "may not vote" in body["detail"], "admins see protocols and A/B assignments"
    assert live_server.request("GET", "/api/labels/next", live_server.admin_token)[0] == 403
    assert refused(live_server.vote(people["l2"], "no-such-key", True))
    key = store.key(episode_id)
    assert refused(live_server.vote(people["l2"], key, True)), "a key the queue never served l2 (l1 passed it on)"
    assert live_server.request("GET", f"/api/labels/frames/{key}/0/wrist", people["l2"])[0] == 404
    assert live_server.vote(people["l2"], "not.a.key", True)[0] == 422, "keys are [A-Za-z0-9_-]"
    assert live_server.serve_label(people["l2"], key)
    for body, field in [({"success": "maybe"}, "success"), ({}, "success"), ({"success": 1}, "success"),
                        ({"success": True, "extra": 1}, "extra")]:
        status, answer = live_server.request("POST", f"/api/labels/{key}/vote", people["l2"], body)
        assert status == 422 and answer["errors"][0]["loc"][-1] == field and field in answer["detail"], answer
    status, answer = live_server.request("GET", "/api/labels/next?skip=bad%20key", people["l2"])
    assert status == 422 and answer["errors"][0]["loc"][:2] == ["query", "skip"], answer
    assert label(live_server, people, episode_id)["votes"] == 2, "bad requests change nothing"


def test_change_only_before_decided_and_every_change_is_audited(live_server, store, people):
    episode_id = store.record()
    assert vote(live_server, store, people["l1"], episode_id, True, "PUT")[0] == 404, "nothing to change yet"
    assert vote(live_server, store, people["l1"], episode_id, True)[0] == 201
    status, body = vote(live_server, store, people["l1"], episode_id, False, "PUT")
    assert status == 200 and body["success"] is False
    undecided_repeat = vote(live_server, store, people["l1"], episode_id, False, "PUT")
    assert vote(live_server, store, people["l2"], episode_id, False)[0] == 201
    assert vote(live_server, store, people["l3"], episode_id, True)[0] == 201
    assert label(live_server, people, episode_id)["success"] is False
    assert refused(vote(live_server, store, people["l1"], episode_id, True, "PUT")), "decided: final"
    assert vote(live_server, store, people["l1"], episode_id, False, "PUT") == undecided_repeat, \
        "a repeated vote answers the same whether or not the item is decided"
    assert refused(vote(live_server, store, people["l4"], episode_id, True)), "never a fourth vote"
    trail = store.rows("SELECT u.name, e.action, e.success FROM vote_events e JOIN users u ON u.id = e.labeler_id "
                       "WHERE e.episode_id = :e ORDER BY e.id", e=episode_id)
    assert [tuple(r) for r in trail] == [("l1", "cast", True), ("l1", "changed", False), ("l2", "cast", False),
                                         ("l3", "cast", True)]


def test_admin_reopens_for_three_new_votes(live_server, store, people):
    episode_id = store.record()
    for labeler in ("l1", "l2", "l3"):
        vote(live_server, store, people[labeler], episode_id, True)
    path = f"/api/episodes/{episode_id}/label/reopen"
    old_key = store.key(episode_id)
    assert live_server.request("POST", path, people["res"], {"reason": "blurry"})[0] == 403
    status, body = live_server.request("POST", path, live_server.admin_token, {"reason": ""})
    assert status == 422 and body["errors"][0]["loc"][-1] == "reason"
    status, body = live_server.request("POST", path, live_server.admin_token, {"reason": "blurry frames"})
    assert status == 200 and body == {"episode_id": episode_id, "decided": False, "success": None, "votes": 0,
                                      "success_votes": 0, "round": 2}
    new_key = store.key(episode_id)
    assert new_key != old_key, "a new round, a new key: earlier voters cannot tell the item was contested"
    for key in (old_key, new_key):
        assert live_server.request("GET", f"/api/labels/frames/{key}/0/wrist", people["l1"])[0] == 404, \
            "no lease carries over into the new round"
    for labeler in ("l1", "l4", "l2"):
        assert vote(live_server, store, people[labeler], episode_id, False)[0] == 201
    assert label(live_server, people, episode_id)["success"] is False
    assert refused(vote(live_server, store, people["l3"], episode_id, False))
    withdrawn = store.rows("SELECT success, round, reason FROM vote_events WHERE episode_id = :e "
                           "AND action = 'withdrawn'", e=episode_id)
    assert [tuple(r) for r in withdrawn] == [(True, 1, "blurry frames")] * 3
    reopened = [e for e in live_server.request("GET", "/api/audit?action=label_reopened", live_server.admin_token)[1]
                if e["target"] == f"episode {episode_id}"]
    assert [(e["actor"], e["detail"]) for e in reopened] == [("admin", {"reason": "blurry frames", "round": 2})]


def test_free_text_with_a_nul_is_refused_and_changes_nothing(live_server, store, people):
    """PostgreSQL stores no NUL in text: the body says so (422, which field) before any query."""
    episode_id = store.record()
    for path, field, token in ((f"/api/episodes/{episode_id}/trash", "reason", people["res"]),
                               (f"/api/episodes/{episode_id}/flags/dismiss", "note", people["res"]),
                               (f"/api/episodes/{episode_id}/label/reopen", "reason", live_server.admin_token)):
        status, body = live_server.request("POST", path, token, {field: "fogged\u0000camera"})
        assert status == 422 and body["errors"][0]["loc"][-1] == field, (path, body)
    status, episode = live_server.request("GET", f"/api/episodes/{episode_id}", people["res"])
    assert status == 200 and episode["trash_reason"] is None
    assert not [e for e in live_server.request("GET", "/api/audit", live_server.admin_token)[1]
                if e["target"] == f"episode {episode_id}"]


# Exactly what a labeler may receive; anything else (protocol, operator, policy, seed, length,
# ground truth, others' votes) would be a leak.
NEXT_KEYS = {"item", "remaining", "tally"}
ITEM_KEYS = {"key", "final", "recent"}
TALLY_KEYS = {"votes", "success", "failure"}
VOTE_KEYS = {"key", "success", "tally"}
URL = re.compile(r"/api/labels/frames/[A-Za-z0-9_-]{24}/[0-4]/(wrist|overhead)")


def test_labeler_endpoints_are_blinded(live_server, store, people):
    blinder = live_server.add_user("blind", "labeler")
    num_steps = 7
    episode_id = store.record(protocol="coverage", operator="secret-operator", success=True, num_steps=num_steps)
    short_id = store.record(num_steps=2)  # fewer steps than recent frames: the first one repeats
    seed, short_seed = (store.scalar("SELECT seed FROM episodes WHERE id = :e", e=e) for e in (episode_id, short_id))
    keys = {store.key(episode_id): episode_id, store.key(short_id): short_id}
    value = lambda url: png_value(get_png(live_server, blinder, url))  # noqa: E731
    seen, served = [], set()
    while True:
        status, body = live_server.request("GET", "/api/labels/next", blinder)
        assert status == 200 and set(body) == NEXT_KEYS and set(body["tally"]) == TALLY_KEYS
        seen.append(body)
        if body["item"] is None:
            break
        item = body["item"]
        assert set(item) == ITEM_KEYS and len(item["recent"]) == RECENT_FRAMES, "always the same count"
        urls = [item["final"]["wrist"], item["final"]["overhead"]] + [u for f in item["recent"] for u in f.values()]
        assert all(URL.fullmatch(url) for url in urls), "a random key and 0..4 back from the end, nothing else"
        assert png_size(get_png(live_server, blinder, item["final"]["wrist"])) == (96, 96), "one size (stored 8x8)"
        if keys.get(item["key"]) == episode_id:  # the final frame (and the one two before) of this episode
            assert value(item["final"]["wrist"]) == frame_value(seed, num_steps)
            assert 255 - value(item["final"]["overhead"]) == frame_value(seed, num_steps)
            assert value(item["recent"][1]["wrist"]) == frame_value(seed, num_steps - 2)
        if keys.get(item["key"]) == short_id:
            assert [value(f["wrist"]) for f in item["recent"]] == [frame_value(short_seed, i) for i in (1, 0, 0, 0)]
        served.add(keys.get(item["key"]))
        status, answer = live_server.vote(blinder, item["key"], False)
        seen.append(answer)
        assert status == 201 and set(answer) == VOTE_KEYS and set(answer["tally"]) == TALLY_KEYS
    assert {episode_id, short_id} <= served
    status, answer = vote(live_server, store, blinder, episode_id, True, "PUT")
    seen.append(answer)
    text = json.dumps(seen)
    for secret in ("coverage", "secret-operator", "protocol", "operator", "policy", "seed", "lift", "simulator",
                   "episode"):
        assert secret not in text
    for path in (f"/api/episodes/{episode_id}", f"/api/episodes/{episode_id}/label", "/api/labels/stats",
                 "/api/labels/disagreements", "/api/episodes"):
        assert live_server.request("GET", path, blinder)[0] in (403, 404), path


def test_operator_never_sees_own_frames_and_keys_are_needed(live_server, store, people):
    own = store.record(operator="op-own")
    key = store.key(own)
    while True:
        status, body = live_server.request("GET", "/api/labels/next", people["op-own"])
        if body["item"] is None:
            break
        assert body["item"]["key"] != key
        assert live_server.vote(people["op-own"], body["item"]["key"], True)[0] == 201
    assert live_server.request("GET", "/api/labels/frames/not-a-key/0/wrist", people["l1"])[0] == 404
    assert live_server.request("GET", "/api/labels/frames/not-a-key/9/wrist", people["l1"])[0] == 422
    assert live_server.request("GET", f"/api/labels/frames/{key}/0/wrist", people["op-own"])[0] == 404
    assert live_server.request("GET", f"/api/labels/frames/{key}/0/wrist")[0] == 401
    seed, steps = store.rows("SELECT seed, num_steps FROM episodes WHERE id = :e", e=own)[0]
    assert png_value(get_png(live_server, people["res"], f"/api/labels/frames/{key}/0/wrist")) == frame_value(seed, steps)
    assert png_value(get_png(live_server, people["res"], f"/api/labels/frames/{key}/2/overhead")) == \
        255 - frame_value(seed, steps - 2)


def test_tally_skip_and_stats(live_server, store, people):
    fresh = live_server.add_user("fresh", "labeler")
    split_id, unanimous_id = store.record(success=True), store.record(success=False)
    status, first = live_server.request("GET", "/api/labels/next", fresh)
    remaining = first["remaining"]
    assert first["tally"] == {"votes": 0, "success": 0, "failure": 0} and remaining >= 2
    skip = first["item"]["key"]
    again = {live_server.request("GET", "/api/labels/next", fresh)[1]["item"]["key"] for _ in range(4)}
    assert again == {skip}, "the labeler's order is fixed: asking again serves the same item"
    status, second = live_server.request("GET", f"/api/labels/next?skip={skip}", fresh)
    assert second["item"]["key"] != skip and second["remaining"] == remaining
    for episode_id, votes in ((split_id, (True, True, False)), (unanimous_id, (False, False, False))):
        for token, success in zip((people["l1"], people["l2"], fresh), votes):
            assert vote(live_server, store, token, episode_id, success)[0] == 201
    status, third = live_server.request("GET", "/api/labels/next", fresh)
    assert third["tally"] == {"votes": 2, "success": 0, "failure": 2} and third["remaining"] == remaining - 2
    status, stats = live_server.request("GET", "/api/labels/stats", people["res"])
    assert status == 200 and stats["decided"] >= 2 and stats["unanimous"] + stats["split"] == stats["decided"]
    decided = store.rows("SELECT v.episode_id, SUM(CASE WHEN v.success THEN 1 ELSE 0 END), e.success FROM votes v "
                         "JOIN episodes e ON e.id = v.episode_id GROUP BY v.episode_id, e.success HAVING COUNT(*) = 3")
    assert stats["decided"] == len(decided)
    assert stats["fleiss_kappa"] == pytest.approx(fleiss_kappa([int(n) for _, n, _ in decided]))
    agree = [(n >= 2) == bool(truth) for _, n, truth in decided]
    assert stats["majority_vs_simulator"] == pytest.approx(sum(agree) / len(agree))
    mine = next(row for row in stats["labelers"] if row["labeler"] == "fresh")
    assert mine == {"labeler": "fresh", "votes": 2, "decided_votes": 2, "agreement_with_majority": 0.5,
                    "agreement_with_simulator": 0.5}
    status, split = live_server.request("GET", "/api/labels/disagreements", people["res"])
    found = next(d for d in split if d["episode_id"] == split_id)
    assert found["protocol"] == "vbt" and found["majority"] is True and found["simulator"] is True
    assert [(v["labeler"], v["success"]) for v in found["votes"]] == [("l1", True), ("l2", True), ("fresh", False)]
    assert unanimous_id not in {d["episode_id"] for d in split}
