"""Datasets and their exports through a real `vbt serve` and its worker, as a researcher's
script calls them: listed, shown, exported as jobs (LeRobot as a zip, robomimic as HDF5),
downloaded by their signed links and read back frame by frame; a second request reuses the
first's export; a download cut halfway resumes with a Range request; bad requests name what
is wrong and change nothing; roles other than researcher and admin are refused."""

from __future__ import annotations

import hashlib
import shutil
import time
import urllib.error
import urllib.parse
import urllib.request
import zipfile
from pathlib import Path

import pytest
from sqlalchemy import create_engine, inspect, text

from tests.app.export.checks import check_lerobot, check_robomimic, members
from tests.conftest import start_server


@pytest.fixture(scope="module")
def server(store_root):
    live = start_server(store_root)
    yield live
    live.stop()


@pytest.fixture(scope="module")
def researcher(server) -> str:
    return server.add_user("rita", "researcher")


def exported(server, token: str, body: dict, dataset: str = "d", timeout: float = 300) -> dict:
    """POST the export and poll it until the worker is done with it; the done export."""
    status, job = server.request("POST", f"/api/datasets/{dataset}/exports", token, body)
    assert status in (200, 202), job
    deadline = time.monotonic() + timeout
    while job["status"] in ("queued", "running"):
        assert time.monotonic() < deadline, f"export {job['id']} never finished: {job}"
        time.sleep(0.2)
        status, job = server.request("GET", f"/api/datasets/{dataset}/exports/{job['id']}", token)
        assert status == 200, job
    assert job["status"] == "done", job["error"]
    return job


def download(server, link: str, dest: Path, headers: dict | None = None, append: bool = False) -> tuple[int, dict]:
    """GET the link (no token) into `dest`, streamed in chunks; (status, headers)."""
    request = urllib.request.Request(server.api + link, headers=headers or {})
    try:
        with urllib.request.urlopen(request, timeout=300) as response, open(dest, "ab" if append else "wb") as out:
            shutil.copyfileobj(response, out, 1 << 16)
            return response.status, dict(response.headers)
    except urllib.error.HTTPError as error:
        return error.code, dict(error.headers)


def test_datasets_are_listed_and_shown_to_researchers(server, researcher, sessions):
    status, listed = server.request("GET", "/api/datasets", researcher)
    assert status == 200 and [(d["name"], d["version"]) for d in listed] == [("d", 1)]
    assert listed[0]["label_source"] == "majority" and listed[0]["heldout_episodes"] > 0
    status, shown = server.request("GET", "/api/datasets/d", researcher)
    with sessions() as session:
        expected = members(session, "d", "all")
    assert status == 200 and [(e["id"], e["split"]) for e in shown["episodes"]] == expected
    assert shown["train_steps"] == sum(e["num_steps"] for e in shown["episodes"] if e["split"] == "train")
    assert {e["protocol"] for e in shown["episodes"]} == {"vbt", "play"}
    assert all(isinstance(e["label"], bool) for e in shown["episodes"])
    assert server.request("GET", "/api/datasets/d?version=1", server.admin_token)[1] == shown


def test_other_roles_are_refused(server, researcher, tmp_path):
    for role in ("labeler", "operator"):
        token = server.add_user(f"{role}-x", role)
        assert server.request("GET", "/api/datasets", token)[0] == 403
        assert server.request("GET", "/api/datasets/d", token)[0] == 403
        assert server.request("POST", "/api/datasets/d/exports", token, {"format": "robomimic"})[0] == 403
    assert server.request("GET", "/api/datasets")[0] == 401
    job = exported(server, researcher, {"format": "robomimic", "split": "train"})
    assert download(server, job["download"], tmp_path / "x")[0] == 200, "the link is the credential"
    query = dict(urllib.parse.parse_qsl(urllib.parse.urlsplit(job["download"]).query))
    later = f"/api/exports/{job['id']}/file?expires={int(query['expires']) + 3600}&signature={query['signature']}"
    assert download(server, later, tmp_path / "x")[0] == 403, "a later expiry under the same signature"
    other = f"/api/exports/{job['id'] + 1000}/file?expires={query['expires']}&signature={query['signature']}"
    assert download(server, other, tmp_path / "x")[0] == 403, "another export's id under this one's signature"


def test_lerobot_export_is_the_zipped_folder(server, researcher, sessions, tmp_path):
    job = exported(server, researcher, {"format": "lerobot"})
    assert (job["file_name"], job["progress"]) == ("d-v1-all-lerobot.zip", 1.0)
    status, headers = download(server, job["download"], tmp_path / "d.zip")
    assert status == 200 and headers["content-type"] == "application/zip"
    assert 'filename="d-v1-all-lerobot.zip"' in headers["content-disposition"]
    assert int(headers["content-length"]) == job["bytes"] == (tmp_path / "d.zip").stat().st_size
    with zipfile.ZipFile(tmp_path / "d.zip") as archive:
        assert {i.compress_type for i in archive.infolist()} == {zipfile.ZIP_STORED}
        archive.extractall(tmp_path)
    check_lerobot(tmp_path / "d-v1-all-lerobot", sessions)


def test_robomimic_export_and_splits(server, researcher, sessions, tmp_path):
    job = exported(server, researcher, {"format": "robomimic", "version": 1})
    status, headers = download(server, job["download"], tmp_path / "d.hdf5")
    assert status == 200 and headers["content-type"] == "application/x-hdf5"
    check_robomimic(tmp_path / "d.hdf5", sessions)
    job = exported(server, researcher, {"format": "robomimic", "split": "heldout"})
    assert download(server, job["download"], tmp_path / "heldout.hdf5")[0] == 200
    check_robomimic(tmp_path / "heldout.hdf5", sessions, split="heldout")


def test_a_second_request_reuses_the_export(server, researcher, tmp_path):
    body = {"format": "lerobot", "split": "train", "video": True}
    first = exported(server, researcher, body)
    stored = server.data_dir / "exports" / "d-v1-train-lerobot-video.zip"  # the default store: the data folder
    written = stored.stat()
    status, again = server.request("POST", "/api/datasets/d/exports", researcher, body)
    assert status == 200 and again["id"] == first["id"] and again["status"] == "done"
    assert download(server, again["download"], tmp_path / "second.zip")[0] == 200
    assert stored.stat().st_mtime_ns == written.st_mtime_ns and stored.stat().st_ino == written.st_ino
    assert _digest(tmp_path / "second.zip") == _digest(stored)


def test_a_download_cut_halfway_resumes_with_a_range_request(server, researcher, sessions, tmp_path):
    job = exported(server, researcher, {"format": "robomimic", "split": "train"})
    half = job["bytes"] // 2
    status, headers = download(server, job["download"], tmp_path / "d.hdf5", {"Range": f"bytes=0-{half - 1}"})
    assert status == 206 and headers["content-range"] == f"bytes 0-{half - 1}/{job['bytes']}"
    assert (tmp_path / "d.hdf5").stat().st_size == half
    status, headers = download(server, job["download"], tmp_path / "d.hdf5", {"Range": f"bytes={half}-"}, append=True)
    assert status == 206 and headers["content-range"] == f"bytes {half}-{job['bytes'] - 1}/{job['bytes']}"
    assert _digest(tmp_path / "d.hdf5") == _digest(server.data_dir / "exports" / job["file_name"])
    check_robomimic(tmp_path / "d.hdf5", sessions, split="train")
    status, headers = download(server, job["download"], tmp_path / "tail", {"Range": "bytes=-100"})
    assert status == 206 and (tmp_path / "tail").read_bytes() == (tmp_path / "d.hdf5").read_bytes()[-100:]
    status, headers = download(server, job["download"], tmp_path / "x", {"Range": f"bytes={job['bytes']}-"})
    assert status == 416 and headers["content-range"] == f"bytes */{job['bytes']}"


@pytest.mark.parametrize("method, path, body, status, field", [
    ("POST", "/api/datasets/nope/exports", {"format": "lerobot"}, 404, "no dataset 'nope'"),
    ("POST", "/api/datasets/d/exports", {"format": "lerobot", "version": 9}, 404, "no dataset 'd' version 9"),
    ("POST", "/api/datasets/d/exports", {"format": "csv"}, 422, "format"),
    ("POST", "/api/datasets/d/exports", {}, 422, "format"),
    ("POST", "/api/datasets/d/exports", {"format": "lerobot", "split": "test"}, 422, "split"),
    ("POST", "/api/datasets/d/exports", {"format": "lerobot", "version": 0}, 422, "version"),
    ("POST", "/api/datasets/d/exports", {"format": "robomimic", "video": True}, 422, "video: only the lerobot format"),
    ("GET", "/api/datasets/d/exports/999", None, 404, "export 999"),
    ("GET", f"/api/exports/1/file?expires=1&signature={'0' * 64}", None, 403, "signature"),
    ("GET", "/api/exports/1/file?expires=1&signature=00", None, 422, "signature"),
    ("GET", "/api/datasets/nope", None, 404, "no dataset 'nope'"),
    ("GET", "/api/datasets/d?version=9", None, 404, "no dataset 'd' version 9"),
])
def test_bad_requests_name_the_field_and_change_nothing(server, researcher, method, path, body, status, field):
    before = _snapshot(server)
    got, answer = server.request(method, path, researcher, body)
    assert got == status
    assert isinstance(answer["detail"], str) and field in answer["detail"]  # one error shape (app/api/errors.py)
    assert _snapshot(server) == before


def _snapshot(server) -> tuple:
    """What the store holds (row counts of every table) and which exports exist."""
    engine = create_engine(server.database_url)
    with engine.connect() as db:
        counts = {t: db.execute(text(f'SELECT count(*) FROM "{t}"')).scalar() for t in inspect(db).get_table_names()}
    engine.dispose()
    exports = server.data_dir / "exports"
    return counts, sorted(p.name for p in exports.iterdir()) if exports.exists() else []


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()
