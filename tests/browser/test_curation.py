"""A researcher curates on the landing page in headless Chromium against `vbt serve`: trashes an
episode with a reason, finds it in the trash, restores it, trashes it again; a labeler's queue
never serves it meanwhile, and `vbt trash empty` deletes it."""


def test_researcher_trashes_restores_and_empties(browser, live_server):
    assert live_server.vbt("collect", "--protocol", "success", "--episodes", "2", "--seed", "0", "--image-size", "32").returncode == 0
    researcher = live_server.add_user("curator", "researcher")
    labeler = live_server.add_user("cur-lab", "labeler")
    episodes = live_server.request("GET", "/api/episodes", researcher)[1]
    target = episodes[0]["id"]
    page = browser.new_page()
    page.goto(live_server.api + "/")
    page.fill("#token", researcher)
    page.get_by_role("button", name="Log in").click()
    row = page.locator(f"#episode-rows tr:has(td:first-child:text-is('{target}'))")
    row.get_by_role("button", name="Trash").click()
    page.get_by_text(f"Could not move episode {target}: say why").wait_for()
    page.fill("#trash-reason", "gripper camera fogged")
    row.get_by_role("button", name="Trash").click()
    page.get_by_text(f"Episode {target} is in the trash.").wait_for()
    assert row.count() == 0
    assert target not in [e["id"] for e in live_server.request("GET", "/api/episodes", researcher)[1]]
    assert not live_server.serve_label(labeler, _key(live_server, target))

    page.check("#show-trash")
    row.wait_for()
    assert "trashed: gripper camera fogged" in row.inner_text()
    row.get_by_role("button", name="Restore").click()
    page.get_by_text(f"Episode {target} is back.").wait_for()
    assert live_server.serve_label(labeler, _key(live_server, target)), "back in the queue"

    status, body = live_server.request("POST", f"/api/episodes/{target}/trash", researcher, {"reason": " "})
    assert status == 422 and body["errors"][0]["loc"][-1] == "reason"
    assert live_server.request("POST", f"/api/episodes/{target}/trash", labeler, {"reason": "x"})[0] == 403
    assert live_server.request("POST", f"/api/episodes/{target}/restore", researcher)[0] == 409, "not in the trash"
    assert live_server.request("POST", f"/api/episodes/{target}/trash", researcher, {"reason": "fogged"})[0] == 200
    result = live_server.vbt("trash", "empty")
    assert result.returncode == 0 and f"Deleted 1 episode(s) from the store: {target}." in result.stdout
    assert live_server.request("GET", f"/api/episodes/{target}", researcher)[0] == 404
    assert len(live_server.request("GET", "/api/episodes", researcher)[1]) == len(episodes) - 1
    page.close()


def _key(live_server, episode_id: int) -> str:
    """The episode's queue key, as only the store knows it (a labeler never learns the id)."""
    from sqlalchemy import select

    from app.db.label_queue import refresh_queue
    from app.db.migrate import open_store
    from app.db.models import LabelRequest

    sessions = open_store(live_server.database_url)
    with sessions() as session:
        refresh_queue(session)
        key = session.scalar(select(LabelRequest.key).where(LabelRequest.episode_id == episode_id))
    sessions.kw["bind"].dispose()
    return key
