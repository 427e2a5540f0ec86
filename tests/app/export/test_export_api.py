"""Datasets and their exports through a real `vbt serve`, as a researcher's script calls them:
listed, shown, downloaded (LeRobot as a zip, robomimic as HDF5) and read back frame by frame;
the second download streams the same file; bad requests name what is wrong and change
nothing; roles other than researcher and admin are refused."""

from __future__ import annotations

import hashlib
import shutil
import urllib.error
import urllib.request
import zipfile
from pathlib import Path

import pytest
from sqlalchemy import create_engine, inspect, text

from tests.app.export.checks import check_lerobot, check_robomimic, members
from tests.conftest import start_server


@pytest.fixture(scope="module")
def server(store_root):
    live = start_server(store_root, "--no-worker")
    yield live
    live.stop()


@pytest.fixture(scope="module")
def researcher(server) -> str:
    return server.add_user("rita", "researcher")


def download(server, path: str, token: str, dest: Path) -> tuple[int, dict]:
    """GET `path` into `dest`, streamed in chunks; (status, headers)."""
    request = urllib.request.Request(server.api + path, headers={"Authorization": f"Bearer {token}"})
    try:
        with urllib.request.urlopen(request, timeout=300) as response, open(dest, "wb") as out:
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


def test_other_roles_are_refused(server, tmp_path):
    for role in ("labeler", "operator"):
        token = server.add_user(f"{role}-x", role)
        assert server.request("GET", "/api/datasets", token)[0] == 403
        assert server.request("GET", "/api/datasets/d", token)[0] == 403
        assert download(server, "/api/datasets/d/export?format=robomimic", token, tmp_path / "x")[0] == 403
    assert server.request("GET", "/api/datasets")[0] == 401


def test_lerobot_download_is_the_zipped_folder(server, researcher, sessions, tmp_path):
    status, headers = download(server, "/api/datasets/d/export?format=lerobot", researcher, tmp_path / "d.zip")
    assert status == 200 and headers["content-type"] == "application/zip"
    assert 'filename="d-v1-all-lerobot.zip"' in headers["content-disposition"]
    with zipfile.ZipFile(tmp_path / "d.zip") as archive:
        assert {i.compress_type for i in archive.infolist()} == {zipfile.ZIP_STORED}
        archive.extractall(tmp_path)
    check_lerobot(tmp_path / "d-v1-all-lerobot", sessions)


def test_robomimic_download_and_splits(server, researcher, sessions, tmp_path):
    status, headers = download(server, "/api/datasets/d/export?format=robomimic&version=1", researcher,
                               tmp_path / "d.hdf5")
    assert status == 200 and headers["content-type"] == "application/x-hdf5"
    check_robomimic(tmp_path / "d.hdf5", sessions)
    status, _ = download(server, "/api/datasets/d/export?format=robomimic&split=heldout", researcher,
                         tmp_path / "heldout.hdf5")
    assert status == 200
    check_robomimic(tmp_path / "heldout.hdf5", sessions, split="heldout")


def test_a_second_request_streams_the_same_file(server, researcher, tmp_path):
    path = "/api/datasets/d/export?format=lerobot&split=train&video=true"
    assert download(server, path, researcher, tmp_path / "first.zip")[0] == 200
    cached = server.data_dir / "exports" / "d-v1-train-lerobot-video.zip"
    written = cached.stat()
    assert download(server, path, researcher, tmp_path / "second.zip")[0] == 200
    assert cached.stat().st_mtime_ns == written.st_mtime_ns and cached.stat().st_ino == written.st_ino
    assert _digest(tmp_path / "first.zip") == _digest(tmp_path / "second.zip") == _digest(cached)


@pytest.mark.parametrize("query, status, field", [
    ("/api/datasets/nope/export?format=lerobot", 404, "no dataset 'nope'"),
    ("/api/datasets/d/export?format=lerobot&version=9", 404, "no dataset 'd' version 9"),
    ("/api/datasets/d/export?format=csv", 422, "format"),
    ("/api/datasets/d/export", 422, "format"),
    ("/api/datasets/d/export?format=lerobot&split=test", 422, "split"),
    ("/api/datasets/d/export?format=lerobot&version=0", 422, "version"),
    ("/api/datasets/d/export?format=robomimic&video=true", 422, "video: only the lerobot format"),
    ("/api/datasets/nope", 404, "no dataset 'nope'"),
    ("/api/datasets/d?version=9", 404, "no dataset 'd' version 9"),
])
def test_bad_requests_name_the_field_and_change_nothing(server, researcher, query, status, field):
    before = _snapshot(server)
    got, body = server.request("GET", query, researcher)
    assert got == status
    assert isinstance(body["detail"], str) and field in body["detail"]  # one error shape (app/api/errors.py)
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
