"""`vbt collect --protocol P --episodes N [--seed S]`: scripted episodes into the store, on
random scene seeds (stored with each episode) unless --seed gives the first of a run."""

from __future__ import annotations

import argparse

from tqdm import tqdm

from app.services.collection import collect_scripted, random_seeds
from app.db.migrate import open_store
from vbt_core.data.mixing import parse_mix
from vbt_core.protocols import COLLECTION_PROTOCOLS
from vbt_core.protocols.scripted import DEFAULT_MISS_MIX, MISS_MODES, check_miss_mix
from vbt_core.sim import ShirtGraspEnv, SimConfig


def collect(args: argparse.Namespace) -> int:
    if args.episodes < 1:
        raise SystemExit("vbt collect: --episodes must be >= 1")
    try:
        miss_mix = check_miss_mix(parse_mix(args.miss_mix)) if args.miss_mix else None
    except ValueError as error:
        raise SystemExit(f"vbt collect: {error}") from None
    sessions = open_store()
    env = ShirtGraspEnv(SimConfig(image_height=args.image_size, image_width=args.image_size))
    seeds = random_seeds(args.episodes) if args.seed is None else range(args.seed, args.seed + args.episodes)
    conforming = successes = 0
    with tqdm(total=args.episodes, desc=f"collect {args.protocol}", unit="episode") as bar:
        for episode_id, result in collect_scripted(sessions, env, args.protocol, seeds, miss_mix):
            conforming += result.conforms
            successes += result.success
            bar.update(1)
            bar.set_postfix(id=episode_id, conforming=conforming, success=successes)
    env.close()
    print(f"stored {args.episodes} {args.protocol} episodes: {conforming} conforming, {successes} successful")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("collect", help="record episodes with the scripted operator")
    parser.add_argument("--protocol", required=True, choices=sorted(COLLECTION_PROTOCOLS))
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=None,
                        help="first scene seed, episode i using seed+i (default: random seeds, each stored)")
    parser.add_argument("--operator", choices=["scripted"], default="scripted",
                        help="who acts (humans use the cockpit)")
    parser.add_argument("--miss-mix", action="append",
                        help="VBT only: MODE=SHARE of the deliberate misses, repeatable or comma-separated, "
                             f"shares summing to 1 (modes: {', '.join(MISS_MODES)}; default "
                             + ",".join(f"{m}={s:g}" for m, s in DEFAULT_MISS_MIX.items()) + ")")
    parser.add_argument("--image-size", type=int, default=96, help="camera images are size x size")
    parser.set_defaults(func=collect)
