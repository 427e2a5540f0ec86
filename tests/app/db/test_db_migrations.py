"""Migrations upgrade an empty database, downgrade one step and upgrade again; the models
and the migrations describe the same schema."""

from __future__ import annotations

from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import inspect

from app.db.engine import make_engine
from app.db.migrate import current_revision, downgrade_database, head_revision, upgrade_database
from app.db.models import Base
from tests.conftest import only_sqlite

FIRST = {"users", "episodes", "steps", "frames", "key_events", "datasets", "dataset_episodes"}
LABELING = FIRST | {"label_requests", "votes", "vote_events"}
TABLES = LABELING | {"jobs", "checkpoints", "evaluation_episodes", "workers", "label_leases", "audit_events",
                     "rollout_claims", "episode_flags", "success_models", "success_predictions"}
SUCCESS = {"success_models", "success_predictions"}


def table_names(url: str) -> set[str]:
    engine = make_engine(url)
    try:
        return set(inspect(engine).get_table_names()) - {"alembic_version"}
    finally:
        engine.dispose()


def test_upgrade_empty_downgrade_one_step_upgrade_again(db_url):
    assert current_revision(db_url) is None
    upgrade_database(db_url)
    assert current_revision(db_url) == head_revision()
    assert table_names(db_url) == TABLES
    downgrade_database(db_url, "-1")
    assert current_revision(db_url) == "0016"
    assert "artifact" not in {c["name"] for c in inspect(make_engine(db_url)).get_columns("checkpoints")}
    downgrade_database(db_url, "-1")
    assert current_revision(db_url) == "0015"
    assert table_names(db_url) == TABLES - SUCCESS
    downgrade_database(db_url, "-1")
    assert current_revision(db_url) == "0014"
    assert table_names(db_url) == TABLES - SUCCESS - {"episode_flags"}
    assert "flagged_at" not in {c["name"] for c in inspect(make_engine(db_url)).get_columns("episodes")}
    downgrade_database(db_url, "-1")
    assert current_revision(db_url) == "0013"
    assert "miss_mode" not in {c["name"] for c in inspect(make_engine(db_url)).get_columns("episodes")}
    downgrade_database(db_url, "0012")
    assert table_names(db_url) == TABLES - SUCCESS - {"rollout_claims", "episode_flags"}
    downgrade_database(db_url, "0011")
    columns = {c["name"] for c in inspect(make_engine(db_url)).get_columns("episodes")}
    assert "recorder" in columns and "heartbeat_at" not in columns
    downgrade_database(db_url, "0010")
    assert "trashed_at" not in {c["name"] for c in inspect(make_engine(db_url)).get_columns("episodes")}
    downgrade_database(db_url, "0009")
    assert table_names(db_url) == TABLES - SUCCESS - {"audit_events", "rollout_claims", "episode_flags"}
    downgrade_database(db_url, "0008")
    assert table_names(db_url) == TABLES - SUCCESS - {"audit_events", "label_leases", "rollout_claims", "episode_flags"}
    downgrade_database(db_url, "0007")
    assert "system" not in {c["name"] for c in inspect(make_engine(db_url)).get_columns("users")}
    downgrade_database(db_url, "0006")
    assert table_names(db_url) == TABLES - SUCCESS - {"workers", "label_leases", "audit_events", "rollout_claims", "episode_flags"}
    downgrade_database(db_url, "0005")
    engine = make_engine(db_url)
    with engine.connect() as connection:  # 0006 let jobs be of kind reproduce; 0005 does not
        kinds = next(c["sqltext"] for c in inspect(connection).get_check_constraints("jobs") if "kind" in c["name"])
    engine.dispose()
    assert "evaluate" in kinds and "reproduce" not in kinds
    downgrade_database(db_url, "0004")
    assert current_revision(db_url) == "0004"
    assert "conforms" not in {c["name"] for c in inspect(make_engine(db_url)).get_columns("episodes")}
    downgrade_database(db_url, "0003")
    assert "config" not in {c["name"] for c in inspect(make_engine(db_url)).get_columns("checkpoints")}
    downgrade_database(db_url, "0002")
    assert current_revision(db_url) == "0002"
    assert table_names(db_url) == LABELING
    downgrade_database(db_url, "base")
    assert table_names(db_url) == set()
    upgrade_database(db_url)
    assert table_names(db_url) == TABLES
    upgrade_database(db_url)  # at head already: a no-op


def test_models_match_migrations(db_url):
    upgrade_database(db_url)
    engine = make_engine(db_url)
    with engine.connect() as connection:
        diff = compare_metadata(MigrationContext.configure(connection), Base.metadata)
    engine.dispose()
    assert diff == []


@only_sqlite
def test_sqlite_connections_get_wal_foreign_keys_and_busy_timeout(db_url):
    engine = make_engine(db_url)
    with engine.connect() as connection:
        pragma = lambda name: connection.exec_driver_sql(f"PRAGMA {name}").scalar()  # noqa: E731
        assert pragma("journal_mode") == "wal"
        assert pragma("foreign_keys") == 1
        assert pragma("busy_timeout") > 0
    engine.dispose()
