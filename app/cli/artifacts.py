"""`vbt artifacts prune [--dry-run] [--grace-hours H]`: delete from the artifact store (and
this machine's cache) what no row needs any more (app/services/prune.py)."""

from __future__ import annotations

import argparse
from datetime import timedelta

from app.artifacts import artifact_store
from app.db.migrate import open_store
from app.services.prune import find_garbage, remove


def prune(args: argparse.Namespace) -> int:
    if args.grace_hours < 0:
        raise SystemExit(f"--grace-hours: expected a number of hours >= 0, got {args.grace_hours}")
    store = artifact_store()
    sessions = open_store()
    with sessions() as session:
        garbage = find_garbage(session, store, timedelta(hours=args.grace_hours))
    if not args.dry_run:
        with sessions() as session:  # a transaction of its own: it sees rows registered since
            garbage = remove(session, store, garbage)
    for key in garbage.keys:
        print(f"store  {key}")
    for path in garbage.cached:
        print(f"cache  {path}")
    print(f"{'Would delete' if args.dry_run else 'Deleted'} {len(garbage.keys)} object(s), "
          f"{sum(garbage.keys.values()) / 1e6:.1f} MB, from {store.url}, and {len(garbage.cached)} cached copies, "
          f"{sum(garbage.cached.values()) / 1e6:.1f} MB.")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("artifacts", help="the artifact store: prune what no row needs")
    commands = parser.add_subparsers(dest="artifacts_command", required=True)
    pruning = commands.add_parser("prune", help="delete unregistered checkpoint tars, finished runs' resume tars "
                                                "and cached copies no checkpoint names")
    pruning.add_argument("--dry-run", action="store_true", help="list what would go; delete nothing")
    pruning.add_argument("--grace-hours", type=float, default=1.0,
                         help="only what is older than this (a tar just uploaded is about to be registered; "
                              "0 only while nothing trains, evaluates or loads a checkpoint)")
    pruning.set_defaults(func=prune)
