"""The research page in headless Chromium against a real `vbt serve` whose default worker
runs the job: start a small training from the page, watch it finish, open the value view."""

from __future__ import annotations

import json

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
    page.fill("#train-dataset", "d")
    page.fill("#train-steps", "30")
    page.fill("#train-batch", "8")
    page.click("#train-form summary")
    page.fill("#train-net", json.dumps(TINY_NET))
    page.click("#train-form button[type=submit]")
    page.wait_for_function("document.querySelector('#job-rows tr td:nth-child(4)')?.textContent === 'done'",
                           timeout=120_000)
    assert page.text_content("#status") == ""
    page.wait_for_selector("#loss-plot .uplot")
    page.wait_for_selector("#value-plot .uplot", timeout=60_000)
    steps = int(page.get_attribute("#value-plot", "data-steps"))
    assert steps > 0
    assert "successful_grasp at step" in page.text_content("#value-events")
    over = page.locator("#value-plot .u-over")
    over.scroll_into_view_if_needed()
    box = over.bounding_box()
    over.hover(position={"x": box["width"] * 0.6, "y": box["height"] / 2})
    page.mouse.move(box["x"] + box["width"] * 0.61, box["y"] + box["height"] / 2)
    page.wait_for_function("document.querySelector('#frame-step').textContent !== '0'")
    page.wait_for_function("document.querySelector('#frame-overhead').src.startsWith('blob:')")
    hovered = int(page.text_content("#frame-step"))
    assert 0 < hovered < steps
    page.wait_for_selector("#hist-plot .uplot")
    page.click("#key-refresh")
    page.wait_for_selector("#key-rows tr")
    assert "±" in page.text_content("#key-rows")
