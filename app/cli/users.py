"""`vbt users add NAME --role R` (prints the token once, alone on the last line), `vbt users list`."""

from __future__ import annotations

import argparse

from app.auth import add_user
from app.db.migrate import open_store
from app.db.models import ROLES
from app.db.queries import list_users


def add(args: argparse.Namespace) -> int:
    sessions = open_store()
    try:
        with sessions.begin() as session:
            token = add_user(session, args.name, args.role)
    except ValueError as error:
        raise SystemExit(f"vbt users add: {error}") from None
    print(f"Created {args.role} {args.name!r}. Their token, shown only now:")
    print(token)
    return 0


def show(args: argparse.Namespace) -> int:
    with open_store()() as session:
        for user in list_users(session):
            print(f"{user.id:>4}  {user.name:<24} {user.role}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("users", help="add and list users")
    commands = parser.add_subparsers(dest="users_command", required=True)
    add_parser = commands.add_parser("add", help="add a user and print their token")
    add_parser.add_argument("name")
    add_parser.add_argument("--role", required=True, choices=ROLES)
    add_parser.set_defaults(func=add)
    commands.add_parser("list", help="list users").set_defaults(func=show)
