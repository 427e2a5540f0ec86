"""Scripted operators over many seeds: conformance and success rate per protocol.

Prints one JSON object: for each protocol the share of episodes that conform, that end in
success (simulator ground truth), and the mean episode length.
Usage: python bench/protocols.py [--seeds N] [--protocols vbt,success,coverage,play]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from vbt_core.protocols import COLLECTION_PROTOCOLS
from vbt_core.protocols.runner import EpisodeRunner
from vbt_core.protocols.scripted import ScriptedOperator
from vbt_core.sim import ShirtGraspEnv, SimConfig


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument("--protocols", default=",".join(COLLECTION_PROTOCOLS))
    args = parser.parse_args()
    env = ShirtGraspEnv(SimConfig(image_height=32, image_width=32))
    runner = EpisodeRunner(env)
    report: dict = {"seeds": args.seeds}
    for protocol in args.protocols.split(","):
        start = time.perf_counter()
        results = []
        for seed in range(args.seeds):
            results.append(runner.run(protocol, seed, ScriptedOperator(seed).source(protocol, env)))
        report[protocol] = {
            "conformance_rate": float(np.mean([r.conforms for r in results])),
            "success_rate": float(np.mean([r.success for r in results])),
            "mean_steps": float(np.mean([r.num_steps for r in results])),
            "seconds": round(time.perf_counter() - start, 1),
        }
    env.close()
    print(json.dumps(report))


if __name__ == "__main__":
    main()
