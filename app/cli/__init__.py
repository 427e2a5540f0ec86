"""`vbt`: the one command line. Each command group lives in its own module with a
`register(subparsers)` function that adds its parser and sets `func`."""

from __future__ import annotations

import argparse
import sys

from app.cli import (artifacts, backup, bench, collect, dataset, db, episodes, export, flags, reproduce, serve, train,
                     trash, users, worker)

COMMAND_MODULES = [serve, worker, users, collect, episodes, flags, trash, dataset, train, export, reproduce, db, backup,
                   artifacts, bench]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vbt", description="VBT Studio command line.")
    subparsers = parser.add_subparsers(dest="command", required=True)
    for module in COMMAND_MODULES:
        module.register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
