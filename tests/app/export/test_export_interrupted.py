"""`vbt serve` killed with -9 in the middle of writing an export leaves only a partial path,
which the restarted server neither serves nor keeps: the next request writes the whole file."""

from __future__ import annotations

import http.client
import os
import signal
import threading
import time
import zipfile

from tests.app.export.checks import check_lerobot
from tests.app.export.test_export_api import download
from tests.conftest import start_server

EXPORT = "/api/datasets/d/export?format=lerobot&video=true"


def test_a_killed_export_is_never_served(store_root, sessions, tmp_path):
    server = start_server(store_root, "--no-worker")
    token = server.add_user("rita", "researcher")
    exports = server.data_dir / "exports"
    try:
        threading.Thread(target=lambda: _quietly(download, server, EXPORT, token, tmp_path / "lost.zip"),
                         daemon=True).start()
        deadline = time.monotonic() + 60
        while not (exports.exists() and any(".partial-" in p.name for p in exports.iterdir())):
            assert time.monotonic() < deadline, "the export never started"
            time.sleep(0.002)
        os.kill(server.process.pid, signal.SIGKILL)
        server.process.wait(timeout=30)
    finally:
        server.stop()
    left = sorted(p.name for p in exports.iterdir())
    assert left and all(".partial-" in name for name in left)  # half written, under a name nothing serves

    server = start_server(store_root, "--no-worker", admin_token=server.admin_token)
    try:
        status, _ = download(server, EXPORT, token, tmp_path / "d.zip")
    finally:
        server.stop()
    assert status == 200
    assert sorted(p.name for p in exports.iterdir()) == ["d-v1-all-lerobot-video.zip"]  # the partials are gone
    with zipfile.ZipFile(tmp_path / "d.zip") as archive:
        archive.extractall(tmp_path)
    check_lerobot(tmp_path / "d-v1-all-lerobot-video", sessions)


def _quietly(call, *args) -> None:
    try:
        call(*args)
    except (OSError, http.client.HTTPException):
        pass  # the server died under the request, as intended
