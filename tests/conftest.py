"""Shared fixtures: a real `vbt serve` on free loopback ports, and headless Chromium."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.parse
import urllib.request
from dataclasses import dataclass
from pathlib import Path

import pytest

CHROMIUM = "/usr/bin/chromium"
# A throwaway PostgreSQL database (scripts/test-postgres.sh, .ci/run); tests of the store's
# concurrency and crash guards run on it as well as on SQLite, which serialises writers.
POSTGRES_URL = os.environ.get("VBT_TEST_POSTGRES_URL")
STORES = ["sqlite", pytest.param("postgresql", marks=pytest.mark.skipif(
    not POSTGRES_URL, reason="set VBT_TEST_POSTGRES_URL to run against PostgreSQL"))]
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-quic",
                 "--no-first-run", "--disable-component-update", "--disable-sync"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class LiveServer:
    api: str
    cockpit: str
    admin_token: str
    data_dir: Path
    database_url: str
    process: subprocess.Popen

    def request(self, method: str, path: str, token: str | None = None, body: dict | None = None):
        """(status, parsed JSON) of one API call."""
        data = None if body is None else json.dumps(body).encode()
        request = urllib.request.Request(self.api + path, data=data, method=method)
        request.add_header("Content-Type", "application/json")
        if token:
            request.add_header("Authorization", f"Bearer {token}")
        try:
            with urllib.request.urlopen(request, timeout=30) as response:
                return response.status, json.loads(response.read() or b"null")
        except urllib.error.HTTPError as error:
            return error.code, json.loads(error.read() or b"null")

    def add_user(self, name: str, role: str) -> str:
        status, body = self.request("POST", "/api/users", self.admin_token, {"name": name, "role": role})
        assert status == 201, body
        return body["token"]

    def serve_label(self, token: str, key: str) -> bool:
        """Ask `token`'s labeling queue until it serves the item `key` (which leases it to
        them), skipping the others; False if the queue ran out first or refused them (403)."""
        skipped: list[str] = []
        while True:
            query = urllib.parse.urlencode([("skip", k) for k in skipped])
            status, body = self.request("GET", f"/api/labels/next?{query}", token)
            assert status in (200, 403), body
            if status == 403 or body["item"] is None:
                return False
            if body["item"]["key"] == key:
                return True
            skipped.append(body["item"]["key"])

    def vote(self, token: str, key: str, success: bool, method: str = "POST"):
        """(status, body) of a vote on the item `key`."""
        return self.request(method, f"/api/labels/{key}/vote", token, {"success": success})

    def stop(self) -> None:
        """SIGTERM (serve stops its worker and cockpit), then SIGKILL if it hangs."""
        self.process.terminate()
        try:
            self.process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.process.kill()

    def vbt(self, *args: str) -> subprocess.CompletedProcess:
        """Run the `vbt` command line against this server's database."""
        return subprocess.run([sys.executable, "-m", "app.cli", *args], cwd=self.data_dir.parent, env=server_env(self),
                              capture_output=True, text=True, timeout=600)


def server_env(server_or_dir, database_url: str | None = None) -> dict:
    """The environment of a `vbt` process on this data folder: its server's database, or the
    given one, or a SQLite file in the folder."""
    if isinstance(server_or_dir, LiveServer):
        data_dir, database_url = server_or_dir.data_dir, server_or_dir.database_url
    else:
        data_dir = server_or_dir
    env = dict(os.environ)
    env["VBT_DATA_DIR"] = str(data_dir)
    env["VBT_DATABASE_URL"] = database_url or f"sqlite:///{data_dir / 'vbt.db'}"
    return env


def fresh_store(kind: str, tmp_path: Path):
    """A database URL for one test: a new SQLite file, or the (empty) PostgreSQL database,
    whose schema is dropped again afterwards."""
    from app.db.migrate import current_revision, downgrade_database

    if kind == "sqlite":
        yield f"sqlite:///{tmp_path / 'vbt.db'}"
        return
    assert current_revision(POSTGRES_URL) is None, "VBT_TEST_POSTGRES_URL must name an empty database"
    yield POSTGRES_URL
    downgrade_database(POSTGRES_URL, "base")


@pytest.fixture(params=STORES)
def store_url(request, tmp_path):
    yield from fresh_store(request.param, tmp_path)


def start_server(root: Path, *extra: str, database_url: str | None = None, admin_token: str | None = None) -> LiveServer:
    """`vbt serve` on root/vbt-data; a restart (the admin exists, and its first-start token file
    went at the token's first use) passes the token the first start gave."""
    data_dir = root / "vbt-data"
    api_port, cockpit_port = free_port(), free_port()
    log = open(root / "serve.log", "w")
    process = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "serve", "--api-port", str(api_port), "--cockpit-port", str(cockpit_port),
         *extra], cwd=root, env=server_env(data_dir, database_url), stdout=log, stderr=subprocess.STDOUT)
    api = f"http://127.0.0.1:{api_port}"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise RuntimeError(f"vbt serve exited:\n{(root / 'serve.log').read_text()}")
        try:
            urllib.request.urlopen(api + "/api/health", timeout=2)
            break
        except OSError:
            time.sleep(0.3)
    else:
        process.kill()
        raise RuntimeError(f"vbt serve did not come up:\n{(root / 'serve.log').read_text()}")
    token = admin_token or (data_dir / "admin-token").read_text().strip()
    return LiveServer(api, f"http://127.0.0.1:{cockpit_port}", token, data_dir,
                      server_env(data_dir, database_url)["VBT_DATABASE_URL"], process)


@pytest.fixture(scope="module")
def live_server(tmp_path_factory):
    server = start_server(tmp_path_factory.mktemp("serve"))
    yield server
    server.stop()


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield chromium
        chromium.close()
