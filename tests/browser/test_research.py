"""The research page in headless Chromium against a real `vbt serve` whose default worker
runs the job: start a small training from the page, watch it finish, open the value view."""

from __future__ import annotations

import json
import urllib.request

import pytest

from tests.app.worker.seed import TINY_NET, seed_store
from tests.conftest import start_server


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("research")
    seed_store(root / "vbt-data")
    live = start_server(root)  # with its default worker
    yield live
    live.stop()


def test_train_from_the_page_then_inspect_values(browser, server):
    token = server.add_user("rosa", "researcher")
    page = browser.new_page(viewport={"width": 1300, "height": 900})
    page.goto(server.api + "/research.html")
    page.fill("#token", token)
    page.click("#login-form button")
    page.wait_for_selector("#research:not([hidden])")
    page.wait_for_selector("#train-dataset option[value='d']", state="attached")
    # No checkpoint yet: the value view says what to do, with no empty selects or image frames.
    page.wait_for_selector("#values-empty", state="visible")
    assert "Train IQL or AWAC" in page.text_content("#values-empty") and not page.is_visible("#frame-wrist")
    assert not page.is_visible("#datasets-empty")
    page.select_option("#train-dataset", "d")
    page.fill("#train-steps", "1500")
    page.fill("#train-batch", "8")
    page.click("#train-form summary")
    page.fill("#train-net", json.dumps(TINY_NET))
    page.click("#train-form button[type=submit]")
    seen = []  # (job status, loss points plotted), polled while the job runs
    while not seen or seen[-1][0] != "done":
        seen.append(page.evaluate("[document.querySelector('#job-rows tr td:nth-child(4)')?.textContent, "
                                  "Number(document.querySelector('#loss-plot').dataset.points || 0)]"))
        assert len(seen) < 1200, seen[-5:]
        page.wait_for_timeout(100)
    assert page.text_content("#status") == ""
    running = [points for status, points in seen if status == "running" and points > 0]
    assert len(set(running)) >= 2 and running == sorted(running), "the loss plot grows while the job runs"
    page.wait_for_selector("#loss-plot .uplot")
    page.wait_for_selector("#value-plot .uplot", timeout=60_000)
    steps = int(page.get_attribute("#value-plot", "data-steps"))
    assert steps > 0 and not page.is_visible("#values-empty")
    assert "G_t (realised return)" in page.text_content("#value-plot .u-legend")  # the return beside Q and V
    assert "successful_grasp at step" in page.text_content("#value-events")
    over = page.locator("#value-plot .u-over")
    over.scroll_into_view_if_needed()
    box = over.bounding_box()
    requested = []
    page.on("request", lambda request: requested.append(request.url))
    over.hover(position={"x": box["width"] * 0.6, "y": box["height"] / 2})
    page.mouse.move(box["x"] + box["width"] * 0.61, box["y"] + box["height"] / 2)
    page.wait_for_function("document.querySelector('#frame-step').textContent !== '0'")
    page.wait_for_timeout(300)  # both mouse events handled
    hovered = int(page.text_content("#frame-step"))
    assert 0 < hovered < steps

    def fetched():  # the hovered step's own frames, both cameras
        return {c for url in requested for c in ("wrist", "overhead") if url.endswith(f"/frames/{hovered}/{c}")}

    for _ in range(100):
        if fetched() == {"wrist", "overhead"}:
            break
        page.wait_for_timeout(100)
    assert fetched() == {"wrist", "overhead"}, requested
    page.wait_for_selector("#hist-plot .uplot")
    legend = page.text_content("#hist-plot .u-legend")
    assert "train (n=" in legend and "held-out (n=" in legend  # both densities drawn, labelled
    page.click("#key-refresh")
    page.wait_for_selector("#key-rows tr")
    assert "±" in page.text_content("#key-rows")
    key_requests = [url for url in requested if "key-steps" in url]
    checkpoint_id = server.request("GET", "/api/checkpoints", token)[1][0]["id"]
    assert len(key_requests) == 1 and key_requests[0].endswith(f"/api/checkpoints/key-steps?checkpoint={checkpoint_id}")
    summary = server.request("GET", f"/api/checkpoints/key-steps?checkpoint={checkpoint_id}", token)[1][0]
    assert summary["episodes"] > 0  # the page says n and which episodes
    assert page.text_content("#key-set").startswith(f"n = {summary['episodes']}: the held-out vbt episodes of d v1")
    assert ", ".join(map(str, summary["episode_ids"])) in page.text_content("#key-set")
    assert page.text_content("#key-rows td:nth-child(4)") == str(summary["episodes"])
    g_cells = page.eval_on_selector_all("#key-rows td:nth-child(n+11):nth-child(-n+13)", "tds => tds.map(t => t.textContent)")
    assert g_cells[0].startswith(f"{summary['key_steps']['missed_grasp']['g']['mean']:.3f}")  # G beside Q and V
    status, calibration = server.request("GET", f"/api/checkpoints/{checkpoint_id}/calibration", token)
    assert status == 200 and calibration["overall"]["n"] > 0 and calibration["dataset"] == "d"
    q_cells = page.eval_on_selector_all("#key-rows td:nth-child(n+5):nth-child(-n+7)", "tds => tds.map(t => t.textContent)")
    charts = page.locator("#key-plot svg.bars")
    assert charts.count() == 2  # Q and V
    bars = charts.nth(0).locator("rect")
    assert bars.count() == sum(cell != "n/a" for cell in q_cells) > 0  # one bar per measured key step
    shown = sorted(round(float(bars.nth(i).get_attribute("data-mean")), 3) for i in range(bars.count()))
    assert shown == sorted(float(cell.split(" ")[0]) for cell in q_cells if cell != "n/a")

    # An A/B evaluation from the page; its table fills in as labelers vote, with no click.
    page.select_option("#eval-checkpoints", index=0)
    page.fill("#eval-episodes", "2")
    page.click("#eval-form button[type=submit]")
    page.wait_for_function("[...document.querySelectorAll('#job-rows tr')].some(r => r.children[1].textContent === "
                           "'evaluate' && r.children[3].textContent === 'done')", timeout=240_000)
    page.locator("#job-rows tr", has_text="evaluate").get_by_role("button", name="Results").click()
    page.wait_for_selector("#eval-rows tr")
    cells = page.eval_on_selector_all("#eval-rows tr td", "tds => tds.map(t => t.textContent)")
    assert cells[2:9] == ["d v1", "iql", "0", "1500", "10", "2", "0"]  # dataset, algo, seed, steps, beta, episodes, labeled
    assert cells[9] == "n/a"  # success by labelers: none labeled yet
    for i in range(3):
        voter = server.add_user(f"voter{i}", "labeler")
        while (item := server.request("GET", "/api/labels/next", voter)[1].get("item")) is not None:
            assert server.vote(voter, item["key"], False)[0] == 201
    page.wait_for_function("document.querySelector('#eval-rows tr td:nth-child(9)').textContent === '2'")
    assert page.text_content("#eval-rows tr td:nth-child(10)") == "0.0% ± 0.0"


def test_researcher_scrubs_an_episode_in_the_episode_browser(browser, server):
    """After the training and evaluation above: filter, open an episode, step with the arrow
    keys, play with space, see its key events on the timeline and a checkpoint's Q and V."""
    token = server.add_user("eve-browser", "researcher")
    vbt_missed = [e for e in server.request("GET", "/api/episodes?protocol=vbt", token)[1]
                  if any(k["kind"] == "missed_grasp" for k in e["key_events"])]
    page = browser.new_page(viewport={"width": 1300, "height": 1000})
    page.goto(server.api + "/episodes.html")
    page.fill("#token", token)
    page.click("#login-form button")
    page.wait_for_selector("#browser:not([hidden])")
    page.select_option("#f-protocol", "vbt")
    page.select_option("#f-event", "missed_grasp")
    page.click("#filters button")
    page.wait_for_function(f"document.querySelectorAll('#episode-rows tr').length === {len(vbt_missed)}")
    assert page.text_content("#count").startswith(f"{len(vbt_missed)} episode(s) match")
    episode = vbt_missed[0]
    assert episode["miss_mode"] in ("premature", "near")  # the scripted operator's default mix
    row_text = page.text_content(f"#episode-rows tr[data-id='{episode['id']}']")
    assert f"vbt ({episode['miss_mode']})" in row_text  # how it missed on purpose, in the list
    page.click(f"#episode-rows tr[data-id='{episode['id']}']")
    page.wait_for_selector("#v-wrist[data-step='0']")
    assert page.text_content("#v-summary").startswith(f"vbt ({episode['miss_mode']} miss)")
    assert page.text_content("#v-steps") == str(episode["num_steps"])
    marks = page.eval_on_selector_all("#timeline line.event", "ls => ls.map(l => l.dataset.kind)")
    assert sorted(marks) == sorted(k["kind"] for k in episode["key_events"])
    requested = []
    page.on("request", lambda request: requested.append(request.url))
    page.click("#v-summary")  # focus out of the form
    for _ in range(3):
        page.keyboard.press("ArrowRight")
    page.wait_for_selector("#v-wrist[data-step='3']")
    assert any(url.endswith(f"/api/episodes/{episode['id']}/frames/3/overhead") for url in requested)
    shown = page.evaluate("fetch(document.querySelector('#v-wrist').src).then(r => r.arrayBuffer())"
                          ".then(b => Array.from(new Uint8Array(b)))")
    stored = urllib.request.urlopen(urllib.request.Request(
        f"{server.api}/api/episodes/{episode['id']}/frames/3/wrist", headers={"Authorization": f"Bearer {token}"}))
    assert bytes(shown) == stored.read(), "the frame shown is the stored one"
    page.keyboard.press(" ")
    page.wait_for_function("Number(document.querySelector('#v-step').textContent) > 6")
    page.keyboard.press(" ")
    assert page.text_content("#v-playing") == "paused"
    for _ in range(5):  # back over frames already shown: none fetched again
        page.keyboard.press("ArrowLeft")
    page.wait_for_timeout(500)
    fetched = [url for url in requested if f"/api/episodes/{episode['id']}/frames/" in url]
    assert len(fetched) == len(set(fetched)), "each frame fetched once"

    page.select_option("#v-checkpoint", index=1)
    page.wait_for_selector("#timeline polyline.q")
    points = page.get_attribute("#timeline polyline.q", "points").split()
    assert len(points) == episode["num_steps"]  # one Q per step

    rollout = server.request("GET", "/api/episodes?protocol=evaluation", token)[1][0]["id"]
    every = [e["id"] for e in server.request("GET", "/api/episodes", token)[1]]
    # The voters above called every queued episode a failure, rollouts and collection alike.
    assert [e["id"] for e in server.request("GET", "/api/episodes?label=failure", token)[1]] == every
    assert server.request("GET", "/api/episodes?label=success", token)[1] == []
    assert server.request("GET", "/api/episodes?label=undecided", token)[1] == []
    page.goto(server.api + f"/episodes.html?episode={rollout}")
    page.wait_for_selector("#v-wrist[data-step='0']")
    assert page.text_content("#v-label").startswith("Labelers: failure (0 of 3 votes for success")
    page.close()

    assert server.request("GET", "/api/episodes?dataset=nope", token)[0] == 404
    operator = server.add_user("op-nothing", "operator")
    assert server.request("GET", "/api/episodes", operator)[1] == [], "operators see their own only"
    assert server.request("GET", "/api/episodes?label=failure", operator)[0] == 403, "votes are researchers'"
    assert server.request("GET", "/api/episodes?dataset=d", operator)[0] == 403
    assert server.request("GET", f"/api/episodes/{rollout}/steps", operator)[0] == 404
    assert server.request("GET", f"/api/episodes/{rollout}/frames/0/wrist", operator)[0] == 404
    labeler = server.add_user("lab-nothing", "labeler")
    assert server.request("GET", f"/api/episodes/{rollout}/steps", labeler)[0] == 404
    page = browser.new_page()
    page.goto(server.api + "/episodes.html")
    page.evaluate(f"localStorage.setItem('vbt-token', '{labeler}')")
    page.reload()
    page.get_by_text("Labelers see episodes only through the blinded labeling queue").wait_for()
    assert page.locator("#browser").is_hidden()
    page.close()


def test_researcher_branches_from_the_step_under_the_cursor(browser, server):
    """After the training above: the research page's value view links the step under the
    cursor to the episode browser, which draws Q over a grid of actions there (the stored
    action ringed, its cell the served Q) and plays the policy on from that step in a job."""
    token = server.add_user("bea-branch", "researcher")
    page = browser.new_page(viewport={"width": 1300, "height": 1000})
    page.goto(server.api + "/research.html")
    page.fill("#token", token)
    page.click("#login-form button")
    page.wait_for_selector("#value-plot .uplot", timeout=60_000)
    page.wait_for_selector("#branch-link:not([hidden])")
    link = page.get_attribute("#branch-link", "href")
    assert link.startswith("/episodes.html?episode=") and "&step=0&checkpoint=" in link
    episode_id, checkpoint_id = int(link.split("episode=")[1].split("&")[0]), int(link.split("checkpoint=")[1])
    step = 3
    page.goto(server.api + link.replace("&step=0", f"&step={step}"))
    page.wait_for_selector("#v-branch:not([hidden])")
    page.wait_for_selector(f"#v-wrist[data-step='{step}']")
    page.click("#v-branch-grid")
    page.wait_for_selector("#v-branch-heatmap rect")
    grid = server.request("GET", f"/api/checkpoints/{checkpoint_id}/q-grid?episode={episode_id}&step={step}", token)[1]
    assert page.locator("#v-branch-heatmap rect").count() == 2 * len(grid["dx"]) * len(grid["dy"])
    stored = grid["stored"]
    ringed = page.locator(f"#v-branch-heatmap rect[data-dx='{stored['dx']}'][data-dy='{stored['dy']}']"
                          f"[data-gripper='{int(stored['gripper'] > 0.5)}']")
    served = server.request("GET", f"/api/checkpoints/{checkpoint_id}/values?episode={episode_id}", token)[1]["q"][step]
    assert float(ringed.get_attribute("data-q")) == pytest.approx(served, abs=1e-5)
    assert page.locator("#v-branch-heatmap circle.stored").count() == 1
    page.fill("#v-branch-rollouts", "2")
    page.click("#v-branch-play")
    page.wait_for_function("document.querySelector('#v-branch-note').textContent.includes('mean discounted return')",
                           timeout=240_000)
    note = page.text_content("#v-branch-note")
    assert f"From step {step}, the stored action then the policy, 2 rollouts" in note and "critic's Q" in note
    job = next(j for j in server.request("GET", "/api/jobs", token)[1] if j["kind"] == "analyze")
    summary = server.request("GET", f"/api/jobs/{job['id']}", token)[1]["metrics"][-1]["summary"]
    assert summary["q"] == pytest.approx(served, abs=1e-5) and len(summary["returns"]) == 2
    status, body = server.request("POST", "/api/jobs", token, {"kind": "analyze", "checkpoint_id": checkpoint_id,
                                                               "episode_id": episode_id, "step": 10_000})
    assert status == 422 and "step: expected 0.." in body["detail"]
    page.close()
