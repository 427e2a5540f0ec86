"""`vbt trash add ID --reason R`, `vbt trash restore ID`, `vbt trash list`, and `vbt trash
empty`: the only command that deletes episodes (those no dataset or A/B evaluation holds)."""

from __future__ import annotations

import argparse

from app.db import trash
from app.cli.transaction import in_one_transaction
from app.db.migrate import open_store
from app.db.queries import list_episodes


def add(args: argparse.Namespace) -> int:
    in_one_transaction("vbt trash add", lambda session: trash.trash(session, args.id, None, args.reason))
    print(f"Episode {args.id} is in the trash: out of the labeling queue and of new datasets.")
    return 0


def restore(args: argparse.Namespace) -> int:
    in_one_transaction("vbt trash restore", lambda session: trash.restore(session, args.id, None))
    print(f"Episode {args.id} is back.")
    return 0


def show(args: argparse.Namespace) -> int:
    with open_store()() as session:
        for episode in list_episodes(session, trashed=True):
            print(f"{episode.id:>6}  {episode.protocol:<10} {episode.trashed_at:%Y-%m-%d %H:%M}  {episode.trash_reason}")
    return 0


def empty(args: argparse.Namespace) -> int:
    deleted, kept = in_one_transaction("vbt trash empty", lambda session: trash.empty(session, None))
    print(f"Deleted {len(deleted)} episode(s) from the store: {', '.join(map(str, deleted)) or 'none'}.")
    if kept:
        print(f"Kept {len(kept)} that datasets or A/B evaluations hold: {', '.join(map(str, kept))}.")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("trash", help="move episodes to the trash and back, or empty it")
    commands = parser.add_subparsers(dest="trash_command", required=True)
    add_parser = commands.add_parser("add", help="move an episode to the trash")
    add_parser.add_argument("id", type=int)
    add_parser.add_argument("--reason", required=True, help="why (kept in the audit trail)")
    add_parser.set_defaults(func=add)
    restore_parser = commands.add_parser("restore", help="bring an episode back from the trash")
    restore_parser.add_argument("id", type=int)
    restore_parser.set_defaults(func=restore)
    commands.add_parser("list", help="the episodes in the trash").set_defaults(func=show)
    commands.add_parser("empty", help="delete the trashed episodes no dataset or evaluation holds").set_defaults(func=empty)
