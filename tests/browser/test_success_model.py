"""The success model in headless Chromium against `vbt serve` and its worker: a researcher
queues its training from the labels-quality page and reads its held-out accuracy and
calibration line there; an admin reopens, from the review page, a majority it contradicts."""

import time

from app.db.migrate import open_store
from tests.app.labels.success_store import build


def log_in(browser, live_server, path, token):
    page = browser.new_page(viewport={"width": 1300, "height": 900})
    page.set_default_timeout(60_000)
    page.goto(live_server.api + path)
    page.locator("#token").fill(token)
    page.get_by_role("button", name="Log in").click()
    return page


def test_researcher_trains_the_model_and_admin_reopens_a_majority_it_doubts(browser, live_server):
    sessions = open_store(live_server.database_url)
    built = build(sessions)
    sessions.kw["bind"].dispose()
    researcher = live_server.add_user("model-res", "researcher")

    page = log_in(browser, live_server, "/labels-quality.html", researcher)
    page.get_by_text("no success model yet").wait_for()
    page.get_by_role("button", name="Train the success model").click()
    page.get_by_text("queued: a worker trains it").wait_for()
    job_id = int(page.text_content("#train-status").split()[1])
    deadline = time.monotonic() + 300
    while (job := live_server.request("GET", f"/api/jobs/{job_id}", researcher)[1])["status"] not in ("done", "failed"):
        assert time.monotonic() < deadline, job
        time.sleep(1)
    assert job["status"] == "done", job["error"]
    page.reload()  # the tab keeps its token
    page.get_by_text("48 (24 success)").wait_for()
    accuracy = float(page.text_content("#model-vs-simulator").split("%")[0])
    assert accuracy >= 90 and "of 48" in page.text_content("#model-vs-simulator")
    left_out = int(page.text_content("#model-left-out").split()[0])  # the 2 wrong majorities at least
    assert left_out >= len(built["wrong"])
    points = page.locator("#calibration polyline").first.get_attribute("points").split()
    assert len(points) >= 2  # the line runs between bins
    page.close()

    flagged = live_server.request("GET", "/api/episodes?flag=model_vs_label&limit=100", researcher)[1]
    assert set(built["wrong"]) <= {e["id"] for e in flagged}
    doubted = built["wrong"][0]
    for item in live_server.request("GET", "/api/review?limit=100", researcher)[1]:  # keep every other flagged episode, so the doubted one comes up
        if item["id"] != doubted:
            assert live_server.request("POST", f"/api/episodes/{item['id']}/flags/dismiss", researcher, {})[0] == 200

    page = log_in(browser, live_server, "/review.html", researcher)
    page.get_by_text("1 flagged episode(s) wait for review.").wait_for()
    assert page.is_hidden("#r-reopen")  # reopening is an admin's
    page.close()
    page = log_in(browser, live_server, "/review.html", live_server.admin_token)
    page.get_by_text("1 flagged episode(s) wait for review.").wait_for()
    assert int(page.text_content("#r-id")) == doubted and "model_vs_label" in page.text_content("#r-flags")
    page.keyboard.press("o")
    page.get_by_text(f"Reopened episode {doubted}'s labels").wait_for()
    label = live_server.request("GET", f"/api/episodes/{doubted}/label", live_server.admin_token)[1]
    assert not label["decided"]
    events = live_server.request("GET", "/api/audit", live_server.admin_token)[1]
    assert (events[0]["action"], events[0]["target"]) == ("label_reopened", f"episode {doubted}")
    page.close()
