"""`vbt backup OUT`: a consistent copy of the live store (SQLite or PostgreSQL); `vbt restore
FILE`: bring one back into an empty store (then migrated to this version's schema)."""

from __future__ import annotations

import argparse
from pathlib import Path

from sqlalchemy.engine import make_url

from app.db.backup import BackupError, backup, restore
from app.settings import get_settings


def _store() -> tuple[str, str]:
    url = get_settings().database_url
    return url, make_url(url).render_as_string(hide_password=True)


def make_backup(args: argparse.Namespace) -> int:
    url, shown = _store()
    try:
        backup(url, args.out)
    except BackupError as error:
        raise SystemExit(f"vbt backup: {error}") from None
    print(f"Backed up {shown} to {args.out} ({Path(args.out).stat().st_size / 1e6:.1f} MB).")
    return 0


def restore_backup(args: argparse.Namespace) -> int:
    url, shown = _store()
    try:
        revision = restore(args.backup, url)
    except BackupError as error:
        raise SystemExit(f"vbt restore: {error}") from None
    print(f"Restored {args.backup} into {shown} (schema revision {revision}).")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("backup", help="a consistent copy of the live store (VACUUM INTO / pg_dump)")
    parser.add_argument("out", type=Path, help="the backup file to write (never overwritten)")
    parser.set_defaults(func=make_backup)
    parser = subparsers.add_parser("restore", help="bring a backup back into an empty store")
    parser.add_argument("backup", type=Path, help="a file `vbt backup` wrote")
    parser.set_defaults(func=restore_backup)
