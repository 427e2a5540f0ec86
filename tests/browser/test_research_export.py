"""The research page's datasets table in headless Chromium against a real `vbt serve` and its
worker: each dataset is listed with its Export buttons, which show the export job's progress
and then download its file by the signed link; the files match the store."""

from __future__ import annotations

import zipfile

import pytest

from app.db.migrate import open_store
from tests.app.export.checks import check_lerobot, check_robomimic
from tests.app.worker.seed import seed_store
from tests.conftest import start_server


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("research-export")
    seed_store(root / "vbt-data")
    live = start_server(root)
    yield live
    live.stop()


def test_export_buttons_download_the_dataset(browser, server, tmp_path):
    sessions = open_store(server.database_url)
    page = browser.new_page(accept_downloads=True)
    page.goto(server.api + "/research.html")
    page.fill("#token", server.add_user("rosa", "researcher"))
    page.click("#login-form button")
    page.wait_for_selector("#dataset-rows tr")
    cells = page.eval_on_selector_all("#dataset-rows tr td", "tds => tds.map(t => t.textContent)")
    assert cells[:2] == ["d", "1"] and cells[5] == "simulator, 100% success"  # a VBT dataset holds successes only

    with page.expect_download(timeout=180_000) as download:
        page.click("#dataset-rows button[data-format=lerobot]")
        page.wait_for_function("/queued|exporting/.test(document.querySelector('.export-status').textContent)")
    assert download.value.suggested_filename == "d-v1-all-lerobot.zip"
    download.value.save_as(tmp_path / "d.zip")
    with zipfile.ZipFile(tmp_path / "d.zip") as archive:
        archive.extractall(tmp_path)
    check_lerobot(tmp_path / "d-v1-all-lerobot", sessions)
    link = page.locator(".export-status a")
    assert link.text_content() == "download d-v1-all-lerobot.zip" and "signature=" in link.get_attribute("href")

    page.select_option("#dataset-rows .export-split", "heldout")
    with page.expect_download(timeout=180_000) as download:
        page.click("#dataset-rows button[data-format=robomimic]")
    assert download.value.suggested_filename == "d-v1-heldout-robomimic.hdf5"
    download.value.save_as(tmp_path / "heldout.hdf5")
    check_robomimic(tmp_path / "heldout.hdf5", sessions, split="heldout")
    sessions.kw["bind"].dispose()
