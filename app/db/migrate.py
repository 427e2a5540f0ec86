"""Schema upgrades through Alembic, callable from the app and the CLI.

`open_store()` is the usual entry: it upgrades the database to head on first use (an empty
database included), marks episodes whose writer died as incomplete, and hands back a
session factory."""

from __future__ import annotations

from pathlib import Path

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy.orm import Session, sessionmaker

from app.db.engine import make_engine, make_session_factory
from app.db.interrupted import mark_interrupted
from app.settings import get_settings

REPO_ROOT = Path(__file__).resolve().parents[2]


def alembic_config(url: str | None = None) -> Config:
    config = Config(str(REPO_ROOT / "alembic.ini"))
    config.set_main_option("script_location", str(REPO_ROOT / "migrations"))
    config.attributes["database_url"] = url or get_settings().database_url
    config.attributes["configure_logging"] = False
    return config


def head_revision() -> str:
    return ScriptDirectory.from_config(alembic_config()).get_current_head()


def current_revision(url: str | None = None) -> str | None:
    engine = make_engine(url)
    try:
        with engine.connect() as connection:
            return MigrationContext.configure(connection).get_current_revision()
    finally:
        engine.dispose()


def upgrade_database(url: str | None = None, revision: str = "head") -> None:
    """Bring the schema to `revision` (default head); a no-op when it is there already."""
    if revision == "head" and current_revision(url) == head_revision():
        return
    command.upgrade(alembic_config(url), revision)


def downgrade_database(url: str | None, revision: str) -> None:
    command.downgrade(alembic_config(url), revision)


def open_store(url: str | None = None) -> sessionmaker[Session]:
    """Upgrade the database at `url` (default: settings) to head, mark interrupted
    recordings incomplete, and return a session factory."""
    url = url or get_settings().database_url
    upgrade_database(url)
    sessions = make_session_factory(make_engine(url))
    mark_interrupted(sessions)
    return sessions
