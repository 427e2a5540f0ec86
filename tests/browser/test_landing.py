"""The lab lead's first hour on the landing page: log in, add users, see the episodes."""


def test_lab_lead_logs_in_adds_users_and_sees_episodes(browser, live_server):
    result = live_server.vbt("collect", "--protocol", "vbt", "--episodes", "2", "--seed", "0", "--image-size", "32")
    assert result.returncode == 0, result.stderr
    page = browser.new_page()
    page.goto(live_server.api + "/")
    page.fill("#token", "wrong")
    page.get_by_role("button", name="Log in").click()
    page.get_by_text("Login failed").wait_for()
    page.fill("#token", live_server.admin_token)
    page.get_by_role("button", name="Log in").click()
    page.get_by_text("admin (admin)").wait_for()
    tokens = {}
    for name, role in [("ada", "operator"), ("lab1", "labeler"), ("lab2", "labeler"), ("lab3", "labeler"),
                       ("rae", "researcher")]:
        page.fill("#new-name", name)
        page.select_option("#new-role", role)
        page.click("text=Add user")
        page.get_by_text(f"Token for {name}").wait_for()
        tokens[name] = page.inner_text("#new-token").rsplit(" ", 1)[-1]
    assert live_server.request("GET", "/api/users/me", tokens["lab2"])[1]["role"] == "labeler"
    assert page.locator("#user-rows tr").count() == 7  # admin, "scripted" (collect) and these five
    assert "missed_grasp@" in page.inner_text("#episode-rows")
    ids = [int(i) for i in page.locator("#episode-rows tr td:first-child").all_inner_texts()]
    assert len(ids) == 2 and ids[0] > ids[1], "the newest episode comes first"
    assert page.inner_text("#episode-count") == "2 episode(s), newest first."

    ada = page.locator("#user-rows tr", has_text="ada")
    ada.get_by_role("button", name="New token").click()
    page.get_by_text("New token for ada").wait_for()
    new = page.inner_text("#new-token").rsplit(" ", 1)[-1]
    assert live_server.request("GET", "/api/users/me", tokens["ada"])[0] == 401, "the old token died"
    assert live_server.request("GET", "/api/users/me", new)[1]["name"] == "ada"
    ada.get_by_role("button", name="Revoke").click()
    page.get_by_text("Revoked ada's token").wait_for()
    assert live_server.request("GET", "/api/users/me", new)[0] == 401
    assert "revoked" in page.locator("#user-rows tr", has_text="ada").inner_text()
    trail = page.locator("#audit-rows tr")
    assert "admin\ttoken_revoked\tada" in trail.first.inner_text()  # newest first
    assert trail.count() == 8  # admin (first start), five users added, ada's token rotated and revoked
    assert page.locator("#user-rows tr", has_text="scripted").get_by_role("button").count() == 0
    page.reload()  # the token is remembered
    page.get_by_text("admin (admin)").wait_for()
    page.close()
