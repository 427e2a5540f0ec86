"""A real store per test (the suite's: a SQLite file, or a PostgreSQL database), upgraded to head."""

from __future__ import annotations

import pytest

from app.db.migrate import open_store
from tests.conftest import new_database


@pytest.fixture
def db_url(tmp_path) -> str:
    return new_database(tmp_path)


@pytest.fixture
def sessions(db_url):
    factory = open_store(db_url)
    yield factory
    factory.kw["bind"].dispose()
