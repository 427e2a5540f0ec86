"""Training throughput of a grid's seeds on this machine: grad steps per second summed over
seeds, three ways, measured in one run; prints one JSON.

    python bench/seeds.py [--algo iql] [--seeds 2] [--steps 400]

- `one_seed`: one training run alone, XLA using every core (what `vbt train` does);
- `processes`: `--seeds` runs at once, each its own process limited to cores / seeds threads
  (what `vbt reproduce` does), their rates summed over the window they all ran in;
- `vmap`: one program updating all seeds at once (jax.vmap over the stacked agents) against
  one seed's update, both on the same batch in one process: the gradient step alone.

Each rate is the median of the `steps_per_s` that `train` logs (every 20 steps, the first
window, with the compile, dropped) on random 96x96 episodes (bench/train.py's data)."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def child(algo: str, steps: int, seed: int) -> dict:
    """One training run; its logged rates and when it ran."""
    sys.path.insert(0, str(HERE))
    from train import random_dataset

    from vbt_core.learn.config import TrainConfig
    from vbt_core.learn.train import train

    rates: list[float] = []
    start = time.time()
    with tempfile.TemporaryDirectory() as workdir:
        train(TrainConfig(algo=algo, steps=steps, seed=seed, log_every=20, checkpoint_every=steps),
              random_dataset(), workdir, on_metrics=lambda step, m: rates.append(m["steps_per_s"]))
    return {"steps_per_s": float(np.median(rates[1:])), "start": start, "end": time.time()}


def vmap_child(algo: str, seeds: int, repeats: int = 30) -> dict:
    """ms per learn step: one seed's, and all seeds' under one vmapped program."""
    sys.path.insert(0, str(HERE))
    import jax
    import jax.numpy as jnp
    from train import random_dataset

    from vbt_core.learn.agent import create_agent
    from vbt_core.learn.algorithms import ALGORITHMS
    from vbt_core.learn.config import TrainConfig
    from vbt_core.learn.learner import augment_batch, learn, split_key
    from vbt_core.learn.source import at_image_size, observation_spec

    config = TrainConfig(algo=algo).learning_part()
    update = ALGORITHMS[algo].update
    batch = at_image_size(random_dataset(), config.network.image_size).sample(config.batch_size, np.random.default_rng(0))
    agents = [create_agent(TrainConfig(algo=algo, seed=s), observation_spec(batch["observations"])) for s in range(seeds)]
    _, aug_key, loss_key = split_key(agents[0].rng)
    prepared = jax.device_put(augment_batch(aug_key, update.prepare(batch, config), config))
    treedef = jax.tree.structure(agents[0])  # stacked by leaves: the optimiser's statics are per instance
    stacked = treedef.unflatten([jnp.stack(leaves) for leaves in zip(*[jax.tree.leaves(a) for a in agents])])
    batches = jax.tree.map(lambda x: jnp.stack([x] * seeds), prepared)
    keys = jnp.stack([loss_key] * seeds)
    together = jax.jit(jax.vmap(lambda a, b, k: learn(a, b, k, config, update.loss)))

    def ms(fn) -> float:
        jax.block_until_ready(fn())
        start = time.perf_counter()
        for _ in range(repeats):
            out = fn()
        jax.block_until_ready(out)
        return (time.perf_counter() - start) / repeats * 1000

    alone = ms(lambda: learn(agents[0], prepared, loss_key, config, update.loss))
    vmapped = ms(lambda: together(stacked, batches, keys))
    return {"one_seed_ms": alone, "all_seeds_ms": vmapped}


def spawn(args: list[str], threads: int | None) -> subprocess.Popen:
    env = dict(os.environ)
    if threads is not None:
        env["XLA_FLAGS"] = f"--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads={threads}"
    return subprocess.Popen([sys.executable, __file__, *args], env=env, stdout=subprocess.PIPE, text=True)


def result(process: subprocess.Popen) -> dict:
    out, _ = process.communicate(timeout=3600)
    assert process.returncode == 0, "a measuring process failed"
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algo", default="iql")
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--child", choices=["train", "vmap"])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.child == "train":
        print(json.dumps(child(args.algo, args.steps, args.seed)))
        return
    if args.child == "vmap":
        print(json.dumps(vmap_child(args.algo, args.seeds)))
        return
    cores = len(os.sched_getaffinity(0))
    common = ["--algo", args.algo, "--steps", str(args.steps)]
    load_before = os.getloadavg()[0]
    one = result(spawn(["--child", "train", *common], None))
    runs = [result(p) for p in [spawn(["--child", "train", *common, "--seed", str(s)], max(1, cores // args.seeds))
                                for s in range(args.seeds)]]
    overlap = min(r["end"] for r in runs) - max(r["start"] for r in runs)
    assert overlap > 0, "the seeds' processes must run at the same time for their rates to add up"
    vmapped = result(spawn(["--child", "vmap", "--algo", args.algo, "--seeds", str(args.seeds)], None))
    summed = sum(r["steps_per_s"] for r in runs)
    one_rate = one["steps_per_s"]
    vmap_rate = args.seeds * 1000 / vmapped["all_seeds_ms"]
    print(json.dumps({
        "algo": args.algo, "seeds": args.seeds, "cores": cores, "steps_per_run": args.steps,
        "load_average_before": load_before, "load_average_after": os.getloadavg()[0],
        "one_seed_steps_per_s": round(one_rate, 2),
        "processes": {"steps_per_s_each": [round(r["steps_per_s"], 2) for r in runs],
                      "steps_per_s_summed": round(summed, 2), "speedup": round(summed / one_rate, 2),
                      "threads_each": max(1, cores // args.seeds), "overlap_s": round(overlap, 1)},
        "vmap": {"learn_ms_one_seed": round(vmapped["one_seed_ms"], 1),
                 "learn_ms_all_seeds": round(vmapped["all_seeds_ms"], 1),
                 "speedup": round(vmap_rate / (1000 / vmapped["one_seed_ms"]), 2)},
    }))


if __name__ == "__main__":
    main()
