"""A property-based fuzz (schemathesis) of every operation in /openapi.json, as each role,
against a real `vbt serve` on a seeded store, with every check schemathesis has (server
errors, responses and status codes against the schema, Allow headers, auth, data the schema
accepts or refuses; schemathesis.toml says the allowances). Every check is on by default; the
command line names none, since `--checks all` would override the file's per-operation
allowance. Seeded, so CI sees the same
cases. The admin goes last and never rotates its own token: its run may revoke the others'
tokens, and a run that lost its token would pass on 401s alone, so none may see only 401s."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest
import schemathesis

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
         "-H", f"Authorization: Bearer {server.tokens[role]}",
         "--exclude-name", "POST /api/users/{name}/token", "--max-examples", "12", "--seed", "20261215", "--no-color"],
        capture_output=True, text=True, timeout=900)
    tail = result.stdout[-6000:]
    assert result.returncode == 0, tail
    assert "401 Unauthorized (" not in tail, "operations that answered only 401: the token went during the run"
    counts = re.search(r"(\d+) generated, (\d+) passed(, \d+ skipped)?\n", tail)  # and no failures
    assert counts and int(counts[1]) == int(counts[2]) > 100, tail


def test_every_check_is_on_but_the_allowance():
    """The file as `st run` reads it: every check runs on every operation, in every phase, except
    the created-resource check on a job's study (only a reproduce job has one)."""
    from schemathesis.config import SchemathesisConfig
    from schemathesis.config._checks import _BUILTIN_CHECK_NAMES

    from app.api.main import create_app

    schema = schemathesis.openapi.from_dict(create_app(None).openapi(), config=SchemathesisConfig.from_path(CONFIG))
    allowance = {("GET /api/jobs/{job_id}/study", "ensure_resource_availability"),
                 ("GET /api/jobs/{job_id}/study/{name}", "ensure_resource_availability")}
    off = {(op.label, name)
           for op in (result.ok() for result in schema.get_all_operations())
           for phase in (None, "stateful")
           for name in _BUILTIN_CHECK_NAMES - {"max_response_time"}
           if not schema.config.checks_config_for(operation=op, phase=phase).get_by_name(name=name).enabled}
    assert off == allowance
