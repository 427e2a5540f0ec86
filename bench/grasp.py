"""Grasp reliability: how often a well-placed pinch lifts the shirt, and a near miss misses.

Prints one JSON object. A well-placed grasp aims at the shirt's middle with the scripted
operator's approach noise (1.2 cm); a near miss puts the open gripper's footprint 1-4 cm clear
of the cloth, as the VBT operator does on purpose.
Usage: python bench/grasp.py [--seeds N]
"""

from __future__ import annotations

import argparse
import json
import time

from vbt_core.protocols.scripted import ScriptedOperator
from vbt_core.sim import ShirtGraspEnv, SimConfig


def attempt(env: ShirtGraspEnv, seed: int, on_shirt: bool) -> dict:
    env.reset(seed=seed)
    operator = ScriptedOperator(seed)
    point, info = operator.aim(env, on_shirt), {}
    for action in operator.pinch(env, point, lift=0.35):
        info = env.step(action)[4]
    return info


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=50)
    args = parser.parse_args()
    env = ShirtGraspEnv(SimConfig(image_height=32, image_width=32))
    start = time.perf_counter()
    lifted = sum(attempt(env, seed, on_shirt=True)["success"] for seed in range(args.seeds))
    missed = sum(attempt(env, seed, on_shirt=False)["lift_fraction"] == 0.0 for seed in range(args.seeds))
    env.close()
    print(json.dumps({
        "seeds": args.seeds,
        "well_placed_lift_rate": lifted / args.seeds,
        "near_miss_miss_rate": missed / args.seeds,
        "seconds": round(time.perf_counter() - start, 1),
    }))


if __name__ == "__main__":
    main()
