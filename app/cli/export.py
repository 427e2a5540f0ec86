"""`vbt export NAME --format lerobot|robomimic [--split S] [--version V] [--video] --out PATH`.

LeRobot v3.0 is written as a folder (`LeRobotDataset(repo_id, root=PATH)` opens it),
robomimic as one HDF5 file. A bad request exits naming the field and writes nothing."""

from __future__ import annotations

import argparse
from pathlib import Path

from tqdm import tqdm

from app.db.migrate import open_store
from app.services.export import EXPORT_SPLITS, FORMATS, ExportRequest, plan_export, write_export


def export(args: argparse.Namespace) -> int:
    try:
        request = ExportRequest(args.name, args.format, args.split, args.version, args.video)
        sessions = open_store()
        with sessions() as session:
            steps = plan_export(session, request).steps
        with tqdm(total=steps, desc=f"export {args.name} as {args.format}", unit="step") as bar:
            plan = write_export(sessions, request, Path(args.out), progress=bar.update)
    except (LookupError, ValueError) as error:
        raise SystemExit(f"vbt export: {error}") from None
    print(f"wrote {FORMATS[args.format]}: dataset {plan.dataset.name} version {plan.dataset.version}, "
          f"{args.split} ({len(plan.splits)} episodes, {plan.steps} steps) to {args.out}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("export", help="write a dataset as LeRobot v3.0 or robomimic HDF5")
    parser.add_argument("name", help="the dataset")
    parser.add_argument("--format", required=True, choices=list(FORMATS),
                        help="lerobot: a LeRobot v3.0 folder; robomimic: one HDF5 file")
    parser.add_argument("--split", choices=EXPORT_SPLITS, default="all", help="which episodes (default: all)")
    parser.add_argument("--version", type=int, default=None, help="dataset version (default: the latest)")
    parser.add_argument("--video", action="store_true", help="lerobot: an mp4 per camera instead of PNG images")
    parser.add_argument("--out", required=True, help="the folder (lerobot) or file (robomimic) to write; must not exist")
    parser.set_defaults(func=export)
