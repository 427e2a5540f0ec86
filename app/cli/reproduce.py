"""`vbt reproduce [--scale smoke|small|paper] [--seeds N] [--out DIR]`: the paper's study in
simulation, from scripted collection to REPORT.md (app/services/reproduce.py). Run again with
the same arguments, it picks up where it stopped."""

from __future__ import annotations

import argparse
import json
import os
from dataclasses import replace

from app.services.reproduce import STAGES, Study
from app.settings import get_settings
from vbt_core.study import SCALES
from vbt_core.study.folder import study_folder


def _override(item: str) -> tuple[str, object]:
    name, sep, value = item.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"--train: expected FIELD=VALUE, got {item!r}")
    try:
        return name, json.loads(value)
    except json.JSONDecodeError:
        return name, value  # a bare string, e.g. awac_weights=batch


def _positive(value: str) -> int:
    if not value.isdigit() or int(value) < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number of steps >= 1, got {value!r}")
    return int(value)


def reproduce(args: argparse.Namespace) -> int:
    settings = get_settings()
    scale = SCALES[args.scale]
    if args.seeds is not None:
        scale = scale.with_seeds(args.seeds)
    if args.dataset_steps is not None:
        scale = replace(scale, train_steps_per_dataset=args.dataset_steps)
    out = args.out or study_folder(settings.data_dir, scale.name, args.seeds, args.seed)

    def progress(stage: str, share: float, message: str) -> None:
        print(f"[{stage} {share:4.0%}] {message}", flush=True)

    try:
        study = Study(settings.database_url, settings.data_dir, scale, out, seed=args.seed,
                      train_overrides=dict(args.train), only=tuple(args.only),
                      workers=args.workers or os.cpu_count() or 1,
                      on_progress=progress)
        report = study.run(until=args.until)
    except ValueError as error:
        raise SystemExit(f"vbt reproduce: {error}") from None
    if report is not None:
        print(f"report: {report}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("reproduce", help="run the paper's study in simulation, end to end")
    parser.add_argument("--scale", choices=list(SCALES), default="small",
                        help="smoke: minutes, a check of the pipeline; small: about 105 minutes on 2 "
                             "cores; paper: the paper's sizes, for a GPU")
    parser.add_argument("--seeds", type=int, default=None, help="training seeds of every model (default: the scale's, more for the models Table 1's claims compare)")
    parser.add_argument("--seed", type=int, default=0, help="the study's seed (datasets, training, A/B)")
    parser.add_argument("--out", default=None, help="folder of the report and its state (default: "
                                                    "<data dir>/study-<scale>, the research page's too)")
    parser.add_argument("--dataset-steps", type=_positive, default=None, metavar="N",
                        help="train steps in each dataset (default: the scale's): the data-size lever; "
                             "use its own --out")
    parser.add_argument("--train", action="append", type=_override, default=[], metavar="FIELD=VALUE",
                        help="a TrainConfig field for every model, e.g. beta=3 (a lever; use its own --out)")
    parser.add_argument("--only", action="append", default=[], metavar="DATASET/ALGO",
                        help="run only this model of the grid, e.g. vbt/iql (repeat for more): a lever "
                             "tried on the models whose claims did not hold, with its own --out")
    parser.add_argument("--workers", type=int, default=None,
                        help="processes for collection and evaluation rollouts (default: CPU count)")
    parser.add_argument("--until", choices=STAGES, default=None, help="stop after this stage")
    parser.set_defaults(func=reproduce)
