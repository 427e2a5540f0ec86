"""`vbt train --dataset NAME --algo {bc,awac,iql} [--preset small] [--steps N] [--seed S]`, and
a flag for every other scalar field of TrainConfig (`vbt train --help`)."""

from __future__ import annotations

import argparse

from app.cli.config_flags import add_config_flags, config_values
from app.db.migrate import open_store
from app.services.training import train_config, train_on_dataset
from app.settings import get_settings
from vbt_core.learn import TrainConfig


def run(args: argparse.Namespace) -> int:
    try:
        config = train_config(config_values(args, TrainConfig))
    except ValueError as error:
        raise SystemExit(f"vbt train: {error}") from None

    def show(step: int, metrics: dict) -> None:
        losses = "  ".join(f"{k}={v:.4g}" for k, v in metrics.items() if isinstance(v, float))
        print(f"step {step}: {losses}", flush=True)

    try:
        checkpoint = train_on_dataset(open_store(), get_settings().data_dir, args.dataset, config,
                                      version=args.version, on_metrics=show, progress=True)
    except (LookupError, ValueError) as error:  # no such dataset; BC on failures; a resume that differs
        raise SystemExit(f"vbt train: {error}") from None
    print(f"checkpoint {checkpoint.id} (step {checkpoint.step}) in {checkpoint.path}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("train", help="train BC, AWAC or IQL on a stored dataset",
                                   epilog="Flags left out take TrainConfig's defaults, except --log-every and "
                                          "--checkpoint-every, which scale with --steps (as for a train job).")
    parser.add_argument("--dataset", required=True)
    parser.add_argument("--version", type=int, help="dataset version (default: the latest)")
    add_config_flags(parser, TrainConfig, required=("algo",))
    parser.set_defaults(func=run)
