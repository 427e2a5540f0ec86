"""`vbt worker [--once] [--kinds train,evaluate]`: run queued jobs from the database."""

from __future__ import annotations

import argparse

from app.settings import get_settings


def run(args: argparse.Namespace) -> int:
    from app.db.migrate import open_store
    from app.worker.loop import job_kinds, work

    settings = get_settings()
    overrides = {k: v for k, v in (("worker_heartbeat_s", args.heartbeat), ("worker_timeout_s", args.timeout),
                                   ("worker_kinds", args.kinds)) if v is not None}
    settings = settings.model_copy(update=overrides)
    try:
        job_kinds(settings)
    except ValueError as error:
        raise SystemExit(f"vbt worker: {error}") from None
    try:
        work(open_store(settings.database_url), settings, once=args.once)
    except KeyboardInterrupt:
        pass
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    from app.worker.loop import RUNNABLE_KINDS

    parser = subparsers.add_parser("worker", help="run queued jobs: training, A/B evaluation, the study, ...")
    parser.add_argument("--once", action="store_true", help="exit when the queue is empty")
    parser.add_argument("--kinds", help="comma-separated job kinds to take, e.g. train on a GPU box "
                                        f"(default all: {', '.join(RUNNABLE_KINDS)}; VBT_WORKER_KINDS)")
    parser.add_argument("--heartbeat", type=float, help="seconds between heartbeats (VBT_WORKER_HEARTBEAT_S)")
    parser.add_argument("--timeout", type=float,
                        help="seconds without a heartbeat before a running job is claimed again "
                             "(VBT_WORKER_TIMEOUT_S)")
    parser.set_defaults(func=run)
