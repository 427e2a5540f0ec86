"""A researcher builds a dataset on the datasets page in headless Chromium against `vbt serve`:
the live preview says what it would hold and what is missing, Create draws it, and its episodes
open in the episode browser; the API behind it refuses bad requests and changes nothing then."""


def test_researcher_previews_and_builds_a_dataset(browser, live_server):
    assert live_server.vbt("collect", "--protocol", "vbt", "--episodes", "3", "--seed", "0", "--image-size", "32").returncode == 0
    token = live_server.add_user("dora", "researcher")
    usable = sum(e["num_steps"] for e in live_server.request("GET", "/api/episodes?protocol=vbt", token)[1]
                 if e["success"])
    page = browser.new_page(viewport={"width": 1300, "height": 1000})
    page.goto(live_server.api + "/datasets.html")
    page.fill("#token", token)
    page.click("#login-form button")
    page.wait_for_selector("#preview-rows tr")
    page.fill("#build-steps", str(usable + 500))
    page.wait_for_function("document.querySelector('#preview-draw').textContent.startsWith('It cannot be drawn yet')")
    cells = page.eval_on_selector_all("#preview-rows tr td", "tds => tds.map(t => t.textContent)")
    assert cells[0] == "vbt" and cells[5] == str(usable) and int(cells[7]) >= 500  # usable steps, missing
    assert page.is_disabled("#build-create")
    page.fill("#build-steps", str(usable // 2))
    page.wait_for_function("document.querySelector('#preview-draw').textContent.startsWith('It would hold')")
    assert page.locator("#preview-rows td.missing").count() == 0
    page.fill("#build-name", "vbt-half")
    page.click("#build-create")
    page.get_by_text("Created vbt-half v1").wait_for()
    page.wait_for_selector("#dataset-rows tr[data-dataset='vbt-half v1']")
    assert "simulator, 100% success" in page.text_content("#dataset-rows tr[data-dataset='vbt-half v1']")
    covered = live_server.request("GET", "/api/research/coverage", token)[1]
    page.wait_for_selector("#grasp-plot circle.missed_grasp")
    assert page.locator("#grasp-plot circle.missed_grasp").count() == len(covered["grasps"]["missed_grasp"]) > 0
    assert page.locator("#fold-rows tr").count() == len(covered["folds"])
    assert page.text_content("#thinnest").startswith("Seen least (0 episodes each)")
    members = live_server.request("GET", "/api/datasets/vbt-half", token)[1]["episodes"]
    page.click("#dataset-rows tr[data-dataset='vbt-half v1'] a:text('episodes')")
    page.wait_for_function(f"document.querySelectorAll('#episode-rows tr').length === {len(members)}")
    page.close()

    before = live_server.request("GET", "/api/datasets", token)[1]
    status, body = live_server.request("POST", "/api/datasets/preview", token, {"mix": {"vbt": 0.5}, "steps": 10})
    assert status == 422 and "shares must sum to 1" in body["detail"]
    status, body = live_server.request("POST", "/api/datasets", token, {"name": "too-big", "mix": {"vbt": 1.0},
                                                                         "steps": usable + 500})
    assert status == 409 and "mix: vbt=1 needs" in body["detail"]
    status, body = live_server.request("POST", "/api/datasets", token, {"name": "bad name!", "mix": {"vbt": 1.0},
                                                                         "steps": 10})
    assert status == 422 and body["errors"][0]["loc"][-1] == "name"
    operator = live_server.add_user("op-data", "operator")
    page = browser.new_page()
    page.goto(live_server.api + "/datasets.html")
    page.evaluate(f"localStorage.setItem('vbt-token', '{operator}')")
    page.reload()
    page.get_by_text("role 'operator' may not do this").wait_for()  # the API's 403, said on the page
    page.close()
    assert live_server.request("POST", "/api/datasets", operator, {"name": "x", "mix": {"vbt": 1.0}, "steps": 10})[0] == 403
    assert live_server.request("GET", "/api/datasets", token)[1] == before, "refused requests change nothing"
