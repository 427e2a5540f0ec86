"""`vbt episodes [--protocol P] [--status S] [--json]`: the stored episodes."""

from __future__ import annotations

import argparse
import json

from app.api.schemas import EpisodeOut
from app.db.migrate import open_store
from app.db.models import EPISODE_STATUSES, PROTOCOLS
from app.db.queries import list_episodes

COLUMNS = ("id", "protocol", "status", "num_steps", "success", "lift_fraction", "seed", "operator")


def show(args: argparse.Namespace) -> int:
    sessions = open_store()
    with sessions() as session:
        episodes = [EpisodeOut.model_validate(e).model_dump(mode="json") for e in
                    list_episodes(session, args.protocol, args.status and [args.status])]
    if args.json:
        print(json.dumps(episodes))
        return 0
    print("  ".join(f"{c:>13}" for c in (*COLUMNS, "key_events")))
    for e in episodes:
        events = ",".join(f"{k['kind']}@{k['step']}" for k in e["key_events"]) or "-"
        cells = [f"{e['lift_fraction']:.2f}" if c == "lift_fraction" and e[c] is not None else str(e[c])
                 for c in COLUMNS]
        print("  ".join(f"{cell:>13}" for cell in (*cells, events)))
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("episodes", help="list stored episodes")
    parser.add_argument("--protocol", choices=PROTOCOLS, help="only this protocol")
    parser.add_argument("--status", choices=EPISODE_STATUSES, help="only this status")
    parser.add_argument("--json", action="store_true", help="print a JSON list")
    parser.set_defaults(func=show)
