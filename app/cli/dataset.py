"""`vbt dataset create NAME --mix vbt=1.0 --steps 10000 [--holdout 0.1]` and `vbt dataset list`.

Each create stores the next version of NAME; nothing is overwritten. A bad or unmeetable
request exits with an error naming the field, and stores nothing."""

from __future__ import annotations

import argparse
import json

from app.api.schemas import DatasetOut
from app.db.datasets import LABELERS, create_dataset
from app.db.migrate import open_store
from app.db.models import PROTOCOLS
from app.db.queries import list_datasets
from vbt_core.data.mixing import parse_mix


def create(args: argparse.Namespace) -> int:
    try:
        mix = parse_mix(args.mix, allowed=PROTOCOLS)
        sessions = open_store()
        with sessions.begin() as session:
            dataset = create_dataset(session, args.name, mix, args.steps, args.holdout, args.seed, args.label_source)
            summary = DatasetOut.model_validate(dataset).model_dump(mode="json")
    except ValueError as error:
        raise SystemExit(f"vbt dataset create: {error}") from None
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"dataset {summary['name']} version {summary['version']}: "
              f"{summary['train_episodes']} train episodes ({summary['train_steps']} steps), "
              f"{summary['heldout_episodes']} held out ({summary['heldout_steps']} steps), "
              f"labels from {summary['label_source']}")
    return 0


def show(args: argparse.Namespace) -> int:
    sessions = open_store()
    with sessions() as session:
        datasets = [DatasetOut.model_validate(d).model_dump(mode="json") for d in list_datasets(session)]
    if args.json:
        print(json.dumps(datasets))
        return 0
    for d in datasets:
        mix = ",".join(f"{p}={s:g}" for p, s in d["mix"].items())
        print(f"{d['name']} v{d['version']}  mix {mix}  train {d['train_steps']} steps / "
              f"{d['train_episodes']} episodes  heldout {d['heldout_steps']} / "
              f"{d['heldout_episodes']}  labels {d['label_source']}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("dataset", help="build and list datasets of episodes")
    commands = parser.add_subparsers(dest="dataset_command", required=True)
    new = commands.add_parser("create", help="draw a new dataset (the next version of NAME)")
    new.add_argument("name")
    new.add_argument("--mix", action="append", required=True,
                     help="PROTOCOL=SHARE of steps, repeatable or comma-separated; shares sum to 1 "
                          f"(protocols: {', '.join(PROTOCOLS)})")
    new.add_argument("--steps", type=int, required=True, help="total size in steps, e.g. 10000")
    new.add_argument("--holdout", type=float, default=0.0,
                     help="share of each component's episodes held out (0 <= holdout < 1)")
    new.add_argument("--seed", type=int, default=0, help="seed of the draw and the split")
    new.add_argument("--label-source", choices=list(LABELERS), default="simulator",
                     help="where success labels (and so rewards) come from")
    new.add_argument("--json", action="store_true", help="print the new dataset as JSON")
    new.set_defaults(func=create)
    listing = commands.add_parser("list", help="list datasets")
    listing.add_argument("--json", action="store_true", help="print a JSON list")
    listing.set_defaults(func=show)
