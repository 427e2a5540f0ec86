"""A labeler's queue in headless Chromium against `vbt serve`: log in on the labeling page, vote
with Y and N, skip with S and come back with R, look at the last few frames with L, change the
last vote with C; then a researcher reads the agreement figures and the 2-1 disagreements on
the quality page, and an admin reopens one."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "app" / "labels"))
from label_helpers import Store  # noqa: E402


@pytest.fixture(scope="module")
def store(live_server):
    opened = Store(live_server.database_url)
    yield opened
    opened.close()


def log_in(browser, live_server, path, token):
    page = browser.new_page(viewport={"width": 1300, "height": 900})
    page.goto(live_server.api + path)
    page.locator("#token").fill(token)
    page.get_by_role("button", name="Log in").click()
    return page


def wait_ready(page, votes, remaining):
    page.wait_for_function("([votes, remaining]) => document.querySelector('#queue').dataset.ready === 'true'"
                           " && document.querySelector('#tally-votes').textContent === String(votes)"
                           " && document.querySelector('#remaining').textContent === String(remaining)",
                           arg=[votes, remaining])


def shown_images(page):
    return page.eval_on_selector_all("#item .frames img", "imgs => imgs.map(i => [i.src, i.naturalWidth])")


def test_labeler_votes_with_the_keyboard(browser, live_server, store):
    token = live_server.add_user("kb-labeler", "labeler")
    ids = [store.record(protocol="coverage", operator="hidden-op", success=i == 0) for i in range(3)]
    page = log_in(browser, live_server, "/label.html", token)
    wait_ready(page, 0, 3)
    images = shown_images(page)
    assert len(images) == 2 and all(src.startswith("blob:") and width == 96 for src, width in images)  # stored 8x8
    text = page.locator("body").inner_text()
    assert "coverage" not in text and "hidden-op" not in text

    page.keyboard.press("l")
    page.locator("#recent img").first.wait_for()
    assert page.locator("#recent img").count() == 8  # four earlier frames, both cameras
    page.keyboard.press("y")
    wait_ready(page, 1, 2)
    assert page.locator("#recent").is_hidden()
    assert page.locator("#tally-success").inner_text() == "1"
    page.keyboard.press("s")
    wait_ready(page, 1, 2)
    page.keyboard.press("n")
    wait_ready(page, 2, 1)
    assert page.locator("#empty").is_visible() and page.locator("#skipped-count").inner_text() == "1"
    page.keyboard.press("r")
    wait_ready(page, 2, 1)
    page.keyboard.press("n")
    wait_ready(page, 3, 0)
    assert page.locator("#tally-failure").inner_text() == "2" and page.locator("#empty").is_visible()
    assert page.locator("#last-verdict").inner_text() == "failure"
    page.keyboard.press("c")  # second thoughts on the last one: it was a success
    page.wait_for_function("document.querySelector('#last-verdict').textContent === 'success'")
    page.wait_for_function("document.querySelector('#tally-success').textContent === '2'")

    stored = store.rows("SELECT v.episode_id, v.success FROM votes v JOIN users u ON u.id = v.labeler_id "
                        "WHERE u.name = 'kb-labeler'")
    assert sorted(e for e, _ in stored) == ids and sorted(bool(s) for _, s in stored) == [False, True, True]
    page.close()


def split_vote(live_server, store, prefix, success, votes):
    """An episode three new labelers (prefix0..2) decided with `votes`; returns its id."""
    episode_id = store.record(success=success)
    for i, vote in enumerate(votes):
        voter = live_server.add_user(f"{prefix}{i}", "labeler")
        key = store.key(episode_id)
        assert live_server.serve_label(voter, key) and live_server.vote(voter, key, vote)[0] == 201
    return episode_id


def test_researcher_sees_agreement_and_disagreements(browser, live_server, store):
    split_vote(live_server, store, "q", True, (True, True, False))
    page = log_in(browser, live_server, "/labels-quality.html", live_server.add_user("quality-res", "researcher"))
    page.locator("#quality").wait_for()
    assert page.locator("#kappa").inner_text() not in ("", "n/a")
    row = page.locator("#disagreement-rows tr", has_text="q2: failure")
    row.wait_for()
    assert "q0: success" in row.inner_text() and row.locator("img").count() == 2
    assert row.get_by_role("button", name="Reopen").count() == 0  # reopening is an admin's
    page.close()


def test_admin_reopens_a_disputed_episode_from_the_quality_page(browser, live_server, store):
    split = split_vote(live_server, store, "r", False, (False, True, False))
    page = log_in(browser, live_server, "/labels-quality.html", live_server.admin_token)
    page.locator("#quality").wait_for()
    row = page.locator("#disagreement-rows tr", has_text="r1: success")
    row.get_by_role("button", name="Reopen").click()  # no reason given
    page.wait_for_function("document.querySelector('#status').textContent.includes('reason')")
    assert live_server.request("GET", f"/api/episodes/{split}/label", live_server.admin_token)[1]["decided"]
    row.locator("input").fill("r1 misread the overhead frame")
    row.get_by_role("button", name="Reopen").click()
    row.wait_for(state="detached")
    label = live_server.request("GET", f"/api/episodes/{split}/label", live_server.admin_token)[1]
    assert not label["decided"] and page.text_content("#status") == ""
    page.close()
