"""CLI tests run `vbt` in-process against a real store (the suite's: tests/conftest.py) named by VBT_DATABASE_URL."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from tests.conftest import new_database

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "db"))  # store_helpers


@pytest.fixture
def db_url(tmp_path, monkeypatch) -> str:
    url = new_database(tmp_path)
    monkeypatch.setenv("VBT_DATABASE_URL", url)
    return url
