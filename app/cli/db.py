"""`vbt db upgrade`: bring the configured database (VBT_DATABASE_URL) to the latest schema."""

from __future__ import annotations

import argparse

from sqlalchemy.engine import make_url

from app.db.migrate import current_revision, upgrade_database
from app.settings import get_settings


def upgrade(args: argparse.Namespace) -> int:
    url = get_settings().database_url
    upgrade_database(url, args.revision)
    shown = make_url(url).render_as_string(hide_password=True)
    print(f"{shown}: at revision {current_revision(url)}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("db", help="database schema (Alembic migrations)")
    commands = parser.add_subparsers(dest="db_command", required=True)
    up = commands.add_parser("upgrade", help="upgrade the database schema (default: to head)")
    up.add_argument("revision", nargs="?", default="head", help="target revision (default: head)")
    up.set_defaults(func=upgrade)
