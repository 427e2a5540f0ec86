"""`vbt bench NAME`: run bench/NAME.py from the repository and print its JSON."""

from __future__ import annotations

import argparse
import runpy
import sys
from pathlib import Path

BENCH_DIR = Path(__file__).resolve().parents[2] / "bench"


def available() -> list[str]:
    return sorted(p.stem for p in BENCH_DIR.glob("*.py") if not p.stem.startswith("_"))


def run(args: argparse.Namespace) -> int:
    script = BENCH_DIR / f"{args.name}.py"
    if not script.exists():
        raise SystemExit(f"vbt bench: unknown benchmark {args.name!r}; available: {', '.join(available())}")
    sys.argv = [str(script), *args.args]
    runpy.run_path(str(script), run_name="__main__")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("bench", help="run a benchmark from bench/ and print JSON")
    parser.add_argument("name", help="benchmark name, e.g. sim")
    parser.add_argument("args", nargs=argparse.REMAINDER, help="passed to the benchmark script")
    parser.set_defaults(func=run)
