"""Shared fixtures: a real `vbt serve` on free loopback ports, and headless Chromium."""

from __future__ import annotations

import json
import os
import shutil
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
# The store the whole suite runs on: SQLite files by default. With VBT_TEST_STORE=postgresql
# (and VBT_TEST_POSTGRES_URL naming a database on a throwaway server: scripts/test-postgres.sh)
# every test gets a new PostgreSQL database on that server instead. `make test` runs the suite
# on both when VBT_TEST_POSTGRES_URL is set.
TEST_STORE = os.environ.get("VBT_TEST_STORE", "sqlite")
POSTGRES_URL = os.environ.get("VBT_TEST_POSTGRES_URL")
if TEST_STORE not in ("sqlite", "postgresql") or (TEST_STORE == "postgresql" and not POSTGRES_URL):
    raise pytest.UsageError("VBT_TEST_STORE is sqlite (default) or postgresql, the last with VBT_TEST_POSTGRES_URL set")
only_sqlite = pytest.mark.skipif(TEST_STORE != "sqlite", reason="about the SQLite file itself")
# Machines that share no disk cannot share a SQLite file: where the suite also runs on
# PostgreSQL, such tests run in that pass only (once, on the store such a lab would use).
on_shared_store = pytest.mark.skipif(TEST_STORE == "sqlite" and POSTGRES_URL is not None,
                                     reason="machines that share no disk meet on PostgreSQL: run in its pass")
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
    given one, or the folder's own (`new_database`)."""
    if isinstance(server_or_dir, LiveServer):
        data_dir, database_url = server_or_dir.data_dir, server_or_dir.database_url
    else:
        data_dir = server_or_dir
    env = dict(os.environ)
    env["VBT_DATA_DIR"] = str(data_dir)
    env["VBT_DATABASE_URL"] = database_url or new_database(data_dir)
    return env


_databases: dict[Path, str] = {}


def new_database(folder: Path) -> str:
    """The URL of `folder`'s own empty database on the suite's store (the same URL each time
    for the same folder): a SQLite file in it, or a new database on the PostgreSQL server."""
    folder = Path(folder).resolve()
    if folder not in _databases:  # the folder itself is left to the app, which makes it private
        if TEST_STORE == "sqlite":
            _databases[folder] = f"sqlite:///{folder / 'vbt.db'}"
        else:
            _databases[folder] = _create_postgres_database()
    return _databases[folder]


def copy_data_folder(source: Path, dest: Path) -> None:
    """`dest` becomes a copy of the data folder `source`: its files, and its database."""
    if Path(source).exists():  # PostgreSQL: a store that wrote no files has no folder
        shutil.copytree(source, dest)
    if TEST_STORE == "postgresql":
        from sqlalchemy import make_url

        _databases[Path(dest).resolve()] = _create_postgres_database(template=make_url(new_database(source)).database)


def _create_postgres_database(template: str | None = None) -> str:
    from sqlalchemy import create_engine, make_url, text

    url = make_url(POSTGRES_URL)
    name = f"vbt_{os.getpid()}_{len(_databases)}"
    admin = create_engine(url, isolation_level="AUTOCOMMIT")
    with admin.connect() as connection:
        connection.execute(text(f"CREATE DATABASE {name}" + (f" TEMPLATE {template}" if template else "")))
    admin.dispose()
    return url.set(database=name).render_as_string(hide_password=False)


@pytest.fixture
def store_url(tmp_path):
    return new_database(tmp_path)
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


@pytest.fixture(scope="session", autouse=True)
def settings_data_dir(tmp_path_factory):
    """VBT_DATA_DIR for code run in the test process (the artifact store's default root and
    every cache): a folder of the session's, never the repository's ./vbt-data. A process a
    test starts gets its own (server_env)."""
    os.environ["VBT_DATA_DIR"] = str(tmp_path_factory.mktemp("settings-data-dir"))


@pytest.fixture(scope="session")
def s3_endpoint():
    """An S3-compatible server on loopback: the one scripts/test-s3.sh started (CI), or moto's
    in this process. Moto, not MinIO: MinIO's server comes from its own site, which CI cannot
    reach; moto installs from PyPI and speaks S3's REST API (multipart uploads, Range reads)."""
    if os.environ.get("VBT_TEST_S3_ENDPOINT"):
        yield os.environ["VBT_TEST_S3_ENDPOINT"]
        return
    from moto.server import ThreadedMotoServer

    port = free_port()
    server = ThreadedMotoServer(ip_address="127.0.0.1", port=port, verbose=False)
    server.start()
    yield f"http://127.0.0.1:{port}"
    server.stop()


S3_CREDENTIALS = {"AWS_ACCESS_KEY_ID": "test", "AWS_SECRET_ACCESS_KEY": "test", "AWS_REGION": "us-east-1"}


@pytest.fixture
def s3_env(s3_endpoint, monkeypatch):
    """The VBT_ and AWS_ variables of an artifact store in a new bucket of its own, set in this
    process too (a test's processes pass them on)."""
    import boto3

    bucket = f"vbt-{os.getpid()}-{time.monotonic_ns()}"
    boto3.client("s3", endpoint_url=s3_endpoint, **{k.lower(): v for k, v in S3_CREDENTIALS.items()
                                                     if k != "AWS_REGION"}, region_name="us-east-1"
                 ).create_bucket(Bucket=bucket)
    env = {"VBT_ARTIFACTS_URL": f"s3://{bucket}/lab", "VBT_ARTIFACTS_ENDPOINT": s3_endpoint, **S3_CREDENTIALS}
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    return env


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield chromium
        chromium.close()
