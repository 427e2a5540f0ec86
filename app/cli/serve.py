"""`vbt serve [--host H] [--api-port P] [--cockpit-port Q] [--no-worker]`: start the app."""

from __future__ import annotations

import argparse

from app.settings import get_settings


def run(args: argparse.Namespace) -> int:
    from app.server import serve

    settings = get_settings()
    overrides = {k: v for k, v in (("host", args.host), ("api_port", args.api_port),
                                   ("cockpit_port", args.cockpit_port)) if v is not None}
    serve(settings.model_copy(update=overrides), worker=not args.no_worker)
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("serve", help="start the API, pages and cockpit (loopback by default)")
    parser.add_argument("--host", help="address to bind (default 127.0.0.1, VBT_HOST)")
    parser.add_argument("--api-port", type=int, help="REST API and pages (default 8000, VBT_API_PORT)")
    parser.add_argument("--cockpit-port", type=int, help="viser cockpit (default 8080, VBT_COCKPIT_PORT)")
    parser.add_argument("--no-worker", action="store_true",
                        help="start no background worker (run `vbt worker` elsewhere)")
    parser.set_defaults(func=run)
