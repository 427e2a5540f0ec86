"""A property-based fuzz (schemathesis) of every operation in /openapi.json, as each role,
against a real `vbt serve` on a seeded store: no server errors, no response that violates its
own schema, no status code the schema does not name. Seeded, so CI sees the same cases."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from tests.app.worker.seed import seed_store
from tests.conftest import start_server

ST = Path(shutil.which("st") or Path(__file__).resolve().parents[3] / ".venv" / "bin" / "st")
ROLES = ("admin", "researcher", "operator", "labeler")


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("fuzz")
    seed_store(root / "vbt-data")
    live = start_server(root, "--no-worker")
    live.tokens = {"admin": live.admin_token, **{role: live.add_user(f"fuzz-{role}", role) for role in ROLES[1:]}}
    yield live
    live.stop()


@pytest.mark.parametrize("role", ROLES)
def test_no_operation_fails_or_breaks_its_schema(server, role):
    result = subprocess.run(
        [str(ST), "run", f"{server.api}/openapi.json", "-H", f"Authorization: Bearer {server.tokens[role]}",
         "--checks", "not_a_server_error,response_schema_conformance,status_code_conformance",
         "--max-examples", "12", "--seed", "20261215", "--no-color"],
        capture_output=True, text=True, timeout=900)
    tail = result.stdout[-6000:]
    assert result.returncode == 0, tail
    counts = re.search(r"(\d+) generated, (\d+) passed\n", tail)  # and nothing else: no failures
    assert counts and int(counts[1]) == int(counts[2]) > 100, tail
