"""A real SQLite file per test, upgraded to head."""

from __future__ import annotations

import pytest

from app.db.migrate import open_store


@pytest.fixture
def db_url(tmp_path) -> str:
    return f"sqlite:///{tmp_path / 'vbt.db'}"


@pytest.fixture
def sessions(db_url):
    factory = open_store(db_url)
    yield factory
    factory.kw["bind"].dispose()
