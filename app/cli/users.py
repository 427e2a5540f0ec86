"""`vbt users add NAME --role R` and `vbt users rotate NAME` (each prints a token once, alone on
the last line), `vbt users revoke NAME` (disables the user until a rotate), `vbt users list`."""

from __future__ import annotations

import argparse

from app.auth import add_user, revoke_token, rotate_token
from app.cli.transaction import in_one_transaction
from app.db.migrate import open_store
from app.db.models import ROLES
from app.db.queries import list_users


def add(args: argparse.Namespace) -> int:
    token = in_one_transaction("vbt users add", lambda session: add_user(session, args.name, args.role))
    print(f"Created {args.role} {args.name!r}. Their token, shown only now:")
    print(token)
    return 0


def rotate(args: argparse.Namespace) -> int:
    token = in_one_transaction("vbt users rotate", lambda session: rotate_token(session, args.name))
    print(f"New token for {args.name!r}, shown only now (the old one no longer works):")
    print(token)
    return 0


def revoke(args: argparse.Namespace) -> int:
    in_one_transaction("vbt users revoke", lambda session: revoke_token(session, args.name))
    print(f"Revoked {args.name!r}'s token: they are disabled until `vbt users rotate {args.name}`.")
    return 0


def show(args: argparse.Namespace) -> int:
    with open_store()() as session:
        for user in list_users(session):
            state = "" if user.active or user.system else "  (revoked)"
            print(f"{user.id:>4}  {user.name:<24} {user.role}{state}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("users", help="add and list users")
    commands = parser.add_subparsers(dest="users_command", required=True)
    add_parser = commands.add_parser("add", help="add a user and print their token")
    add_parser.add_argument("name")
    add_parser.add_argument("--role", required=True, choices=ROLES)
    add_parser.set_defaults(func=add)
    for name, func, text in (("rotate", rotate, "give a user a new token (the old one stops working)"),
                             ("revoke", revoke, "revoke a user's token: disabled until rotated")):
        command = commands.add_parser(name, help=text)
        command.add_argument("name")
        command.set_defaults(func=func)
    commands.add_parser("list", help="list users").set_defaults(func=show)
