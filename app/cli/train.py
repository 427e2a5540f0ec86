"""`vbt train --dataset NAME --algo {bc,awac,iql} [--preset small] [--steps N] [--seed S]`."""

from __future__ import annotations

import argparse

from app.db.migrate import open_store
from app.services.training import train_on_dataset
from app.settings import get_settings
from vbt_core.learn import ALGORITHMS, PRESETS, TrainConfig


def run(args: argparse.Namespace) -> int:
    try:
        config = TrainConfig(algo=args.algo, preset=args.preset, steps=args.steps, seed=args.seed,
                             batch_size=args.batch_size)
    except ValueError as error:
        raise SystemExit(f"vbt train: {error}") from None
    settings = get_settings()

    def show(step: int, metrics: dict) -> None:
        losses = "  ".join(f"{k}={v:.4g}" for k, v in metrics.items() if isinstance(v, float))
        print(f"step {step}: {losses}", flush=True)

    try:
        checkpoint = train_on_dataset(open_store(), settings.data_dir, args.dataset, config,
                                      version=args.version, on_metrics=show, progress=True)
    except LookupError as error:
        raise SystemExit(f"vbt train: {error}") from None
    print(f"checkpoint {checkpoint.id} (step {checkpoint.step}) in {checkpoint.path}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("train", help="train BC, AWAC or IQL on a stored dataset")
    parser.add_argument("--dataset", required=True)
    parser.add_argument("--version", type=int, help="dataset version (default: the latest)")
    parser.add_argument("--algo", required=True, choices=tuple(ALGORITHMS))
    parser.add_argument("--preset", default="small", choices=sorted(PRESETS))
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--batch-size", type=int, default=64)
    parser.set_defaults(func=run)
