"""A property-based fuzz (schemathesis) of every operation in /openapi.json, as each role,
against a real `vbt serve` on a seeded store, with every check schemathesis has (server
errors, responses and status codes against the schema, Allow headers, auth, data the schema
accepts or refuses; schemathesis.toml says the one allowance). Seeded, so CI sees the same
cases. The admin goes last and never rotates its own token: its run may revoke the others'
tokens, and a run that lost its token would pass on 401s alone, so none may see only 401s."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from tests.app.worker.seed import seed_store
from tests.conftest import start_server

ST = Path(shutil.which("st") or Path(__file__).resolve().parents[3] / ".venv" / "bin" / "st")
ROLES = ("researcher", "operator", "labeler", "admin")
CONFIG = Path(__file__).with_name("schemathesis.toml")


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("fuzz")
    seed_store(root / "vbt-data")
    live = start_server(root, "--no-worker")
    live.tokens = {"admin": live.admin_token, **{role: live.add_user(f"fuzz-{role}", role) for role in ROLES[:-1]}}
    yield live
    live.stop()


@pytest.mark.parametrize("role", ROLES)
def test_no_operation_fails_or_breaks_its_schema(server, role):
    result = subprocess.run(
        [str(ST), "--config-file", str(CONFIG), "run", f"{server.api}/openapi.json",
         "-H", f"Authorization: Bearer {server.tokens[role]}", "--checks", "all",
         "--exclude-name", "POST /api/users/{name}/token", "--max-examples", "12", "--seed", "20261215", "--no-color"],
        capture_output=True, text=True, timeout=900)
    tail = result.stdout[-6000:]
    assert result.returncode == 0, tail
    assert "401 Unauthorized (" not in tail, "operations that answered only 401: the token went during the run"
    counts = re.search(r"(\d+) generated, (\d+) passed(, \d+ skipped)?\n", tail)  # and no failures
    assert counts and int(counts[1]) == int(counts[2]) > 100, tail
