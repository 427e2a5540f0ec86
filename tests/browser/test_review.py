"""A researcher reviews flagged episodes in headless Chromium against `vbt serve`: the landing page
says how many wait; the review page plays each one's flagged stretch; K keeps it (its flags
dismissed), T trashes it, both in the audit trail; the episode browser filters by flag and
shades the flag's steps on its timeline."""

from app.db.migrate import open_store
from app.services.collection import record_episode
from vbt_core.protocols.perturbed import PerturbingOperator
from vbt_core.protocols.scripted import ScriptedOperator
from vbt_core.sim import ShirtGraspEnv, SimConfig


def record_perturbed(live_server) -> dict[str, int]:
    """One clean scripted Success episode and two with a defect each, into the server's store."""
    sessions, env = open_store(live_server.database_url), ShirtGraspEnv(SimConfig(image_height=32, image_width=32))
    ids = {}
    for seed, defect in ((0, None), (1000, "idle"), (1001, "jitter")):
        operator = PerturbingOperator(seed, defect) if defect else ScriptedOperator(seed)
        ids[defect or "clean"] = record_episode(sessions, env, "success", seed, operator.source("success", env))[0]
    env.close()
    sessions.kw["bind"].dispose()
    return ids


def test_researcher_keeps_one_flagged_episode_and_trashes_another(browser, live_server):
    ids = record_perturbed(live_server)
    researcher = live_server.add_user("reviewer", "researcher")
    flagged = {e["id"]: e["flags"] for e in live_server.request("GET", "/api/episodes", researcher)[1]}
    assert flagged[ids["clean"]] == [] and [f["name"] for f in flagged[ids["idle"]]] == ["idle"]
    page = browser.new_page()
    page.goto(live_server.api + "/")
    page.fill("#token", researcher)
    page.get_by_role("button", name="Log in").click()
    page.get_by_text("2 flagged episode(s) wait for review.").wait_for()

    page.goto(live_server.api + "/episodes.html")
    page.select_option("#f-flag", "idle")
    page.get_by_role("button", name="Filter").click()
    page.get_by_text("1 episode(s) match").wait_for()
    assert page.is_hidden(f"#episode-rows tr[data-id='{ids['jitter']}']")
    page.click(f"#episode-rows tr[data-id='{ids['idle']}']")
    shade = page.locator("#timeline rect[data-flag='idle']")
    shade.wait_for()
    assert float(shade.get_attribute("width")) > 0

    page.goto(live_server.api + "/review.html")
    page.get_by_text("2 flagged episode(s) wait for review.").wait_for()
    first = int(page.text_content("#r-id"))
    flag = flagged[first][0]
    low, high = max(0, flag["start_step"] - 2), flag["end_step"] + 3
    page.wait_for_selector("#r-wrist[data-step]")
    seen = set()
    for _ in range(3):  # it plays: the step shown moves, inside the flagged stretch
        page.wait_for_function("(before) => document.querySelector('#r-wrist').dataset.step !== before",
                               arg=page.get_attribute("#r-wrist", "data-step"))
        seen.add(int(page.get_attribute("#r-wrist", "data-step")))
    assert len(seen) >= 2 and all(low <= s <= high for s in seen), (seen, low, high)
    assert f"{flag['name']}, steps {flag['start_step']}-{flag['end_step']}" in page.text_content("#r-flags")

    page.keyboard.press("k")
    page.get_by_text(f"Kept episode {first}").wait_for()
    page.get_by_text("1 flagged episode(s) wait for review.").wait_for()
    second = int(page.text_content("#r-id"))
    assert second != first
    page.keyboard.press("t")
    page.get_by_text(f"Trashed episode {second}").wait_for()
    page.get_by_text("0 flagged episode(s) wait for review.").wait_for()
    assert page.is_hidden("#r-item")

    kept = live_server.request("GET", f"/api/episodes/{first}", researcher)[1]
    assert kept["trashed_at"] is None and all(f["dismissed"] for f in kept["flags"])
    assert live_server.request("GET", f"/api/episodes/{second}", researcher)[1]["trashed_at"] is not None
    events = live_server.request("GET", "/api/audit", live_server.admin_token)[1]
    assert [(e["action"], e["target"]) for e in events[:2]] == [("episode_trashed", f"episode {second}"),
                                                                  ("flags_dismissed", f"episode {first}")]
    assert events[0]["detail"]["reason"].startswith("review: ")
    assert live_server.request("POST", f"/api/episodes/{first}/flags/dismiss", researcher, {})[0] == 404
    assert live_server.request("GET", "/api/review", live_server.add_user("rev-op", "operator"))[0] == 403

    page.close()
