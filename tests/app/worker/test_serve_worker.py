"""`vbt serve` keeps its worker alive: killed with SIGKILL (as the OOM killer would), another
is started, registers and shows in /api/health; the dead one ages out of the live list."""

from __future__ import annotations

import os
import signal
import time

from tests.conftest import start_server


def test_serve_restarts_a_worker_that_dies(tmp_path, monkeypatch):
    monkeypatch.setenv("VBT_WORKER_HEARTBEAT_S", "0.3")
    monkeypatch.setenv("VBT_WORKER_TIMEOUT_S", "2")
    server = start_server(tmp_path)
    try:
        def live_tags(timeout: float = 60, until=bool) -> list[str]:
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                tags = [w["tag"] for w in server.request("GET", "/api/health", server.admin_token)[1]["workers"]]
                if until(tags):
                    return tags
                time.sleep(0.2)
            raise AssertionError(f"workers never got there: {tags}")

        (first,) = live_tags()
        os.kill(int(first.rsplit(":", 1)[1]), signal.SIGKILL)
        (second,) = live_tags(until=lambda tags: tags and first not in tags)
        assert second != first
        assert "exited (-9); starting another" in (tmp_path / "serve.log").read_text()
    finally:
        server.stop()
