"""Engines and sessions. SQLite gets, on every connection: WAL (readers never block the
recorder, and a kill -9 loses at most the open transaction), synchronous=NORMAL (safe with
WAL against process crashes; only power loss can drop the last commits), foreign keys on,
and a busy timeout so a second process waits instead of failing."""

from __future__ import annotations

import logging
import os
import stat
from pathlib import Path

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session, sessionmaker

from app.settings import get_settings

SQLITE_BUSY_TIMEOUT_MS = 30_000
log = logging.getLogger(__name__)


def _sqlite_pragmas(dbapi_connection, _record) -> None:
    cursor = dbapi_connection.cursor()
    cursor.execute("PRAGMA journal_mode=WAL")
    cursor.execute("PRAGMA synchronous=NORMAL")
    cursor.execute("PRAGMA foreign_keys=ON")
    cursor.execute(f"PRAGMA busy_timeout={SQLITE_BUSY_TIMEOUT_MS}")
    cursor.close()


def private_dir(path: Path) -> Path:
    """`path` (and missing parents) created 0700, or made 0700 if it exists (a Docker volume
    is made 0755), saying so where it cannot be: the store, checkpoints and tokens are the
    lab's, not every local user's."""
    if not path.exists():
        path.mkdir(mode=0o700, parents=True)
    mode = stat.S_IMODE(path.stat().st_mode)
    if mode != 0o700:
        try:
            os.chmod(path, 0o700)  # mkdir's mode is masked by the umask
        except OSError as error:
            log.warning("%s is mode %o, readable by other local users, and cannot be made 0700: %s",
                        path, mode, error)
    return path


def private_file(path: Path) -> None:
    """A SQLite file created 0600 before SQLite opens it (its -wal and -shm files follow the
    database file's mode)."""
    private_dir(path.parent)
    if not path.exists():
        os.close(os.open(path, os.O_WRONLY | os.O_CREAT, 0o600))


def make_engine(url: str | None = None) -> Engine:
    """An engine for `url` (default: settings). A SQLite file's folder is created."""
    url = url or get_settings().database_url
    parsed = make_url(url)
    if parsed.get_backend_name() != "sqlite":
        return create_engine(url, pool_pre_ping=True)
    if parsed.database and parsed.database != ":memory:":
        private_file(Path(parsed.database).expanduser())
    engine = create_engine(url, connect_args={"timeout": SQLITE_BUSY_TIMEOUT_MS / 1000})
    event.listen(engine, "connect", _sqlite_pragmas)
    return engine


def make_session_factory(engine: Engine) -> sessionmaker[Session]:
    # expire_on_commit=False: handlers return objects after the transaction that loaded them.
    return sessionmaker(engine, expire_on_commit=False)
