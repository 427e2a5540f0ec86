"""Side channels of the labeling queue, on a server that sets VBT_LABEL_FRAME_SIZE.

- A frame's bytes tell nothing of how the episode was recorded: every frame served (final and
  recent, both cameras) of episodes recorded smaller than, at and larger than that size has
  the size and the byte length of every other.
- A key passed on cannot be reached: each labeler meets the queue in an order of their own,
  the same each time they ask, and can skip past MAX_SKIPS items of it, not the whole queue."""

from __future__ import annotations

import pytest
from label_helpers import Store, get_png, png_size

from app.db.label_queue import MAX_SKIPS
from tests.conftest import start_server

LABEL_SIZE = 40


@pytest.fixture(scope="module")
def live_server(tmp_path_factory):
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("VBT_LABEL_FRAME_SIZE", str(LABEL_SIZE))
        server = start_server(tmp_path_factory.mktemp("label-frames"))
    yield server
    server.stop()


def _record(live_server, count: int, **kwargs) -> None:
    store = Store(live_server.database_url)
    try:
        for _ in range(count):
            store.record(**kwargs)
    finally:
        store.close()


def test_every_frame_has_one_size_and_one_length(live_server):
    for size in (8, LABEL_SIZE, 64):
        _record(live_server, 1, size=size)
    labeler = live_server.add_user("frames", "labeler")
    lengths, served = set(), 0
    while (item := live_server.request("GET", "/api/labels/next", labeler)[1]["item"]) is not None:
        for frame in [item["final"], *item["recent"]]:
            for url in frame.values():
                png = get_png(live_server, labeler, url)
                assert png_size(png) == (LABEL_SIZE, LABEL_SIZE), url
                lengths.add(len(png))
        assert live_server.vote(labeler, item["key"], True)[0] == 201
        served += 1
    assert served == 3 and len(lengths) == 1, lengths


def _walk(live_server, token: str) -> list[str]:
    """The keys one labeler is served, skipping each, until the queue refuses another skip."""
    skipped: list[str] = []
    while True:
        query = "&".join(f"skip={key}" for key in skipped)
        status, body = live_server.request("GET", f"/api/labels/next?{query}", token)
        if status == 422:
            assert "skip" in body["detail"] and len(skipped) == MAX_SKIPS + 1, body
            return skipped
        assert status == 200 and body["item"] is not None, body
        skipped.append(body["item"]["key"])


def test_skipping_cannot_walk_the_queue_toward_a_chosen_key(live_server):
    _record(live_server, MAX_SKIPS + 20)
    first, second = (live_server.add_user(name, "labeler") for name in ("walker-1", "walker-2"))
    keys = {name: _walk(live_server, token) for name, token in (("first", first), ("second", second))}
    queue = live_server.request("GET", "/api/labels/next", first)[1]
    assert queue["remaining"] >= MAX_SKIPS + 20
    assert len(set(keys["first"])) == MAX_SKIPS + 1, "the cap: the rest stay out of the first labeler's reach"
    assert keys["first"] != keys["second"], "each labeler has an order of their own"
    assert queue["item"]["key"] == keys["first"][0], "asking again serves the same first item: no reroll"
