"""The same store on a real PostgreSQL server, when VBT_TEST_POSTGRES_URL names a throwaway
database (e.g. postgresql+psycopg://vbt:vbt@localhost/vbt_test). The schema is dropped
again afterwards. Skipped otherwise."""

from __future__ import annotations

import os

import numpy as np
import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import delete
from sqlalchemy.exc import IntegrityError
from store_helpers import record_synthetic

from app.db.datasets import create_dataset
from app.db.loading import load_dataset
from app.db.migrate import current_revision, downgrade_database, head_revision, open_store
from app.db.models import Base, Episode

URL = os.environ.get("VBT_TEST_POSTGRES_URL")
pytestmark = pytest.mark.skipif(not URL, reason="set VBT_TEST_POSTGRES_URL to run against PostgreSQL")


@pytest.fixture
def pg_sessions():
    assert current_revision(URL) is None, "VBT_TEST_POSTGRES_URL must name an empty database"
    sessions = open_store(URL)
    yield sessions
    sessions.kw["bind"].dispose()
    downgrade_database(URL, "base")


def test_postgres_round_trip(pg_sessions):
    assert current_revision(URL) == head_revision()
    with pg_sessions.kw["bind"].connect() as connection:
        assert compare_metadata(MigrationContext.configure(connection), Base.metadata) == []
    ids = [record_synthetic(pg_sessions, "coverage", 6, seed, success=seed % 2 == 0) for seed in range(4)]
    with pg_sessions.begin() as session:
        create_dataset(session, "pg", {"coverage": 1.0}, 24, holdout=0.25, seed=0)
    with pg_sessions() as session:
        data = load_dataset(session, "pg")
        batch = data.sample(4, np.random.default_rng(0))
    assert batch["observations"]["wrist"].shape == (4, 4, 16, 16, 3)
    assert len(data) == 18
    with pytest.raises(IntegrityError), pg_sessions.begin() as session:
        session.execute(delete(Episode).where(Episode.id.in_(ids)))
