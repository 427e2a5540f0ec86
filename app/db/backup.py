"""Backups of a live store, and restoring one into an empty store.

SQLite: `VACUUM INTO` writes a consistent, compacted copy from one read transaction, while
writers go on (WAL); restore copies it back with SQLite's online backup API. PostgreSQL:
`pg_dump --format=custom` (one snapshot as well) and `pg_restore`; both must be on the PATH
(Debian: postgresql-client) or under /usr/lib/postgresql/*/bin, of a version no older than the
server. A restore refuses a store that holds anything, then migrates what it restored to head,
so a backup made by an older version comes back current. The files beside the store
(checkpoints, exports, study folders under VBT_DATA_DIR) are plain files: copy them as such."""

from __future__ import annotations

import glob
import os
import shutil
import sqlite3
import subprocess
from contextlib import closing
from pathlib import Path

from sqlalchemy import inspect
from sqlalchemy.engine import URL, make_url

from app.db.engine import make_engine, private_file
from app.db.migrate import current_revision, upgrade_database


class BackupError(Exception):
    """A backup or restore that cannot be done; the message says why and what to do."""


def _sqlite_path(url: URL) -> Path:
    if not url.database or url.database == ":memory:":
        raise BackupError("database_url: an in-memory SQLite store has nothing to back up")
    return Path(url.database).expanduser()


def _tool(name: str) -> str:
    found = shutil.which(name) or next(iter(sorted(glob.glob(f"/usr/lib/postgresql/*/bin/{name}"), reverse=True)), None)
    if found is None:
        raise BackupError(f"{name}: not found; install PostgreSQL's client tools (Debian: postgresql-client)")
    return found


def _libpq(url: URL) -> tuple[str, dict[str, str]]:
    """The URL as libpq reads it, and the environment that carries its password (never argv)."""
    env = dict(os.environ)
    if url.password:
        env["PGPASSWORD"] = str(url.password)
    plain = url.set(drivername="postgresql", password=None)
    return plain.render_as_string(hide_password=False), env


def _run(command: list[str], env: dict[str, str], what: str) -> None:
    result = subprocess.run(command, env=env, capture_output=True, text=True)
    if result.returncode != 0:
        raise BackupError(f"{what} failed: {result.stderr.strip()}")


def backup(database_url: str, out: Path) -> None:
    """A consistent copy of the store at `database_url` into the new file `out` (0600)."""
    url, out = make_url(database_url), Path(out)
    if out.exists():
        raise BackupError(f"out: {out} exists; a backup never overwrites")
    if current_revision(database_url) is None:
        raise BackupError("database_url: not a VBT store (no schema); nothing to back up")
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(out.name + ".partial")  # a killed backup never leaves a file that looks whole
    partial.unlink(missing_ok=True)
    umask = os.umask(0o077)  # the copy is as private as the store
    try:
        if url.get_backend_name() == "sqlite":
            with closing(sqlite3.connect(_sqlite_path(url))) as connection:
                connection.execute("VACUUM INTO ?", (str(partial),))
        else:
            target, env = _libpq(url)
            _run([_tool("pg_dump"), "--format=custom", "--no-owner", f"--file={partial}", target], env, "pg_dump")
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    finally:
        os.umask(umask)
    partial.rename(out)


def _empty(database_url: str) -> bool:
    engine = make_engine(database_url)
    try:
        return not inspect(engine).get_table_names()
    finally:
        engine.dispose()


def restore(backup_file: Path, database_url: str) -> str:
    """Bring a backup into the empty store at `database_url`; returns the revision it is at."""
    url, backup_file = make_url(database_url), Path(backup_file)
    if not backup_file.is_file():
        raise BackupError(f"backup: {backup_file} is not a file")
    if url.get_backend_name() == "sqlite":
        path = _sqlite_path(url)
        if path.exists() and path.stat().st_size and not _empty(database_url):
            raise BackupError(f"database_url: {path} holds a store already; restore goes into an empty one")
        try:
            with closing(sqlite3.connect(f"file:{backup_file}?mode=ro", uri=True)) as source:
                source.execute("SELECT version_num FROM alembic_version").fetchone()  # a VBT store, before any copy
                private_file(path)
                with closing(sqlite3.connect(path)) as target:
                    source.backup(target)
        except sqlite3.OperationalError as error:  # no such table
            raise BackupError(f"backup: {backup_file} holds no VBT store ({error})") from None
        except sqlite3.DatabaseError as error:
            raise BackupError(f"backup: {backup_file} is not a SQLite store ({error})") from None
    else:
        if not _empty(database_url):
            raise BackupError("database_url: the database holds tables already; restore goes into an empty one")
        target, env = _libpq(url)
        # One transaction: a failed restore leaves the database empty, to be tried again.
        _run([_tool("pg_restore"), "--no-owner", "--exit-on-error", "--single-transaction", f"--dbname={target}",
              str(backup_file)], env, "pg_restore")
    if current_revision(database_url) is None:
        raise BackupError(f"backup: {backup_file} holds no VBT store (no schema revision)")
    upgrade_database(database_url)
    return current_revision(database_url)
