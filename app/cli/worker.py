"""`vbt worker [--once]`: run queued jobs (train, evaluate) from the database."""

from __future__ import annotations

import argparse

from app.settings import get_settings


def run(args: argparse.Namespace) -> int:
    from app.db.migrate import open_store
    from app.worker.loop import work

    settings = get_settings()
    overrides = {k: v for k, v in (("worker_heartbeat_s", args.heartbeat), ("worker_timeout_s", args.timeout))
                 if v is not None}
    settings = settings.model_copy(update=overrides)
    try:
        work(open_store(settings.database_url), settings, once=args.once)
    except KeyboardInterrupt:
        pass
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("worker", help="run queued jobs: training and A/B evaluation")
    parser.add_argument("--once", action="store_true", help="exit when the queue is empty")
    parser.add_argument("--heartbeat", type=float, help="seconds between heartbeats (VBT_WORKER_HEARTBEAT_S)")
    parser.add_argument("--timeout", type=float,
                        help="seconds without a heartbeat before a running job is claimed again "
                             "(VBT_WORKER_TIMEOUT_S)")
    parser.set_defaults(func=run)
