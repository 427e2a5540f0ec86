"""`vbt backup` of a live store and `vbt restore` into an empty one, on the suite's store: the copy is consistent while a writer goes on, comes
back whole, is private, never overwrites, and a restore refuses a store that holds anything."""

from __future__ import annotations

import sqlite3
import stat
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from sqlalchemy import func, select

from app.db.backup import BackupError, restore
from app.db.migrate import head_revision, open_store
from app.db.models import Episode, Step
from tests.app.labels.label_helpers import record
from tests.conftest import new_database, server_env


def vbt(data_dir: Path, database_url: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "app.cli", *args], env=server_env(data_dir, database_url),
                          capture_output=True, text=True, timeout=300)


def contents(url: str) -> dict[int, tuple[str, int, int]]:
    """{episode id: (status, num_steps, stored steps)}."""
    sessions = open_store(url)
    with sessions() as session:
        stored = dict(session.execute(select(Step.episode_id, func.count()).group_by(Step.episode_id)).all())
        found = {e.id: (e.status, e.num_steps, stored.get(e.id, 0)) for e in session.scalars(select(Episode))}
    sessions.kw["bind"].dispose()
    return found


@pytest.fixture
def empty_target(store_url, tmp_path):
    """A second, empty store of the same kind to restore into."""
    return new_database(tmp_path / "restored")


def test_backup_a_live_store_and_restore_it(store_url, empty_target, tmp_path):
    sessions = open_store(store_url)
    before = [record(sessions, num_steps=5)[0] for _ in range(3)]
    stop = threading.Event()

    def keep_writing():  # a collection going on while the backup is made
        while not stop.is_set():
            record(sessions, num_steps=3)

    writer = threading.Thread(target=keep_writing)
    writer.start()
    try:
        out = tmp_path / "backups" / "store.bak"
        result = vbt(tmp_path, store_url, "backup", str(out))
        assert result.returncode == 0, result.stderr
    finally:
        stop.set()
        writer.join()
    sessions.kw["bind"].dispose()
    assert stat.S_IMODE(out.stat().st_mode) == 0o600 and not out.with_name("store.bak.partial").exists()
    again = vbt(tmp_path, store_url, "backup", str(out))
    assert again.returncode != 0 and "never overwrites" in again.stderr

    result = vbt(tmp_path, empty_target, "restore", str(out))
    assert result.returncode == 0 and f"schema revision {head_revision()}" in result.stdout, result.stderr
    restored, live = contents(empty_target), contents(store_url)
    assert set(before) <= set(restored) and set(restored) <= set(live)
    for episode_id, (status, num_steps, steps) in restored.items():
        assert steps == num_steps, f"episode {episode_id}: a consistent copy has every step it counts"
        assert live[episode_id] == (status, num_steps, steps) or status == "recording"

    refused = vbt(tmp_path, empty_target, "restore", str(out))
    assert refused.returncode != 0 and "restore goes into an empty one" in refused.stderr
    assert contents(empty_target) == restored, "a refused restore changes nothing"


def test_restore_refuses_what_is_not_a_backup(tmp_path):
    junk = tmp_path / "junk.bak"
    junk.write_bytes(b"not a backup at all" * 100)
    target = f"sqlite:///{tmp_path / 'new' / 'vbt.db'}"
    plain = tmp_path / "plain.db"
    sqlite3.connect(plain).execute("CREATE TABLE t (x)").connection.commit()
    for path, message in ((junk, "is not a SQLite store"), (tmp_path / "missing.bak", "is not a file"),
                          (plain, "holds no VBT store")):
        with pytest.raises(BackupError, match=message):
            restore(path, target)
    assert not (tmp_path / "new" / "vbt.db").exists(), "nothing was copied in"
