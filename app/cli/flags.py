"""`vbt flags backfill [--all]`: quality flags for the episodes stored before they were computed
on save (or, with --all, every episode again); `vbt flags list [--name N]`: the flagged ones."""

from __future__ import annotations

import argparse
from collections import Counter

from sqlalchemy import select

from app.db.flags import backfill as flag_stored
from app.db.migrate import open_store
from app.db.models import EpisodeFlag
from vbt_core.data.flags import FLAG_NAMES


def backfill(args: argparse.Namespace) -> int:
    sessions = open_store()

    def progress(done: int, total: int) -> None:
        if done % 100 == 0 or done == total:
            print(f"flagged {done} of {total}", flush=True)

    count = flag_stored(sessions, everything=args.all, on_episode=progress)
    with sessions() as session:
        names = Counter(session.scalars(select(EpisodeFlag.name).where(EpisodeFlag.dismissed_at.is_(None))))
    print(f"Flagged {count} episode(s). Open flags in the store: "
          + (", ".join(f"{name} {names[name]}" for name in FLAG_NAMES if names[name]) or "none") + ".")
    return 0


def show(args: argparse.Namespace) -> int:
    with open_store()() as session:
        query = select(EpisodeFlag).where(EpisodeFlag.dismissed_at.is_(None)).order_by(EpisodeFlag.episode_id,
                                                                                          EpisodeFlag.start_step)
        if args.name:
            query = query.where(EpisodeFlag.name == args.name)
        for flag in session.scalars(query):
            print(f"{flag.episode_id:>6}  {flag.name:<16} steps {flag.start_step}-{flag.end_step}  {flag.reason}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("flags", help="quality flags: compute them for stored episodes, list them")
    commands = parser.add_subparsers(dest="flags_command", required=True)
    fill = commands.add_parser("backfill", help="flag the episodes not flagged yet (one transaction each: resumable)")
    fill.add_argument("--all", action="store_true", help="every complete episode again")
    fill.set_defaults(func=backfill)
    listing = commands.add_parser("list", help="the open flags, by episode")
    listing.add_argument("--name", choices=FLAG_NAMES, default=None)
    listing.set_defaults(func=show)
