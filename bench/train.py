"""Grad steps per second of BC, AWAC and IQL at a preset, on synthetic batches; prints one JSON.

    python bench/train.py [--preset small] [--batch-size 64] [--seconds 4]

Per algorithm: `grad_steps_per_s` runs the update back to back as the training loop does
(dispatched without waiting, so the next batch's augmentation overlaps this step's
gradient), on a batch already on the device; it is the median of 1 s windows, with the best
window (the figure closest to an idle machine) beside it as `best_window`. Batches come from a TransitionDataset
of random 96x96 frames, downsampled once to the preset's size as `train` does;
`with_sampling` is the rate `train` itself logs on it (sampling prefetched).
FLOPs per step are XLA's cost analysis of the compiled stages; the peak is cores x clock x
32 fp32 FLOP/cycle (AVX2: two FMA units of 8 lanes), and twice that where the CPU has
AVX-512. Other processes on the machine slow every figure: `load_average_*` says how busy
it was. `iql_no_augmentation` shows what the augmentations cost, `iql_separate_encoders`
what the paper's architecture costs (pi and V each with an encoder of their own).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from dataclasses import replace

import jax
import numpy as np

from vbt_core.data import EpisodeArrays, TransitionDataset
from vbt_core.learn.agent import create_agent
from vbt_core.learn.algorithms import ALGORITHMS
from vbt_core.learn.config import AugmentConfig, TrainConfig
from vbt_core.learn.source import at_image_size, observation_spec
from vbt_core.learn.train import train
from vbt_core.sim import SimConfig

STORED_SIZE = SimConfig().image_height  # the cameras as the simulator renders them by default


def random_dataset(episodes: int = 10, steps: int = 50, seed: int = 0) -> TransitionDataset:
    """Episodes of random frames at the stored resolution, as the store loads them."""
    rng = np.random.default_rng(seed)

    def episode(i: int) -> EpisodeArrays:
        frames = lambda: rng.integers(0, 256, (steps + 1, STORED_SIZE, STORED_SIZE, 3), np.uint8)  # noqa: E731
        actions = np.concatenate([rng.uniform(-0.05, 0.05, (steps, 3)), rng.integers(0, 2, (steps, 2))], 1)
        return EpisodeArrays(i, frames(), frames(), rng.uniform(0.2, 0.6, (steps + 1, 3)).astype(np.float32),
                             rng.integers(0, 2, steps + 1).astype(np.float32), actions.astype(np.float32),
                             np.arange(steps) == steps - 1, np.zeros(steps, bool))

    data = [episode(i) for i in range(episodes)]
    return TransitionDataset(data, {e.episode_id: e.episode_id % 2 == 0 for e in data})


def peak_gflops() -> dict:
    cores = len(os.sched_getaffinity(0))
    mhz = max(float(line.split(":")[1]) for line in open("/proc/cpuinfo") if line.startswith("cpu MHz"))
    flags = next(line for line in open("/proc/cpuinfo") if line.startswith("flags")).split()
    peak = {"cores": cores, "clock_ghz": round(mhz / 1000, 3), "avx2_fma": round(cores * mhz * 32 / 1000, 1)}
    if "avx512f" in flags:
        peak["avx512_fma"] = 2 * peak["avx2_fma"]
    return peak


def windows(run_steps, seconds: float, window: float = 1.0) -> tuple[list[float], int]:
    """Steps per second in consecutive windows of about `window` seconds, and steps run."""
    rates, total, end = [], 0, time.perf_counter() + seconds
    while time.perf_counter() < end:
        start, n = time.perf_counter(), 0
        while time.perf_counter() - start < window:
            run_steps(4)
            n += 4
        rates.append(n / (time.perf_counter() - start))
        total += n
    return rates, total


def bench(config: TrainConfig, seconds: float, source: TransitionDataset) -> dict:
    rng = np.random.default_rng(0)
    batch = at_image_size(source, config.network.image_size).sample(config.batch_size, rng)  # as `train` does
    agent = create_agent(config, observation_spec(batch["observations"]))
    update = ALGORITHMS[config.algo].update
    static = config.learning_part()  # as `train` passes it: training_rate reuses these compiles
    flops = update.compiled_flops(agent, batch, static)
    device_batch = jax.device_put(batch)
    state = {"agent": agent}

    def steps(n):
        for _ in range(n):
            state["agent"], metrics = update(state["agent"], device_batch, static)
        jax.block_until_ready(metrics)

    steps(3)
    cpu = time.process_time()
    rates, n = windows(steps, seconds)
    cpu_ms = (time.process_time() - cpu) / n * 1000
    median = float(np.median(rates))
    return {"grad_steps_per_s": round(median, 2), "best_window": round(max(rates), 2),
            "with_sampling": training_rate(config, source, median * seconds / 2), "cpu_ms_per_step": round(cpu_ms, 1),
            "gflop_per_step": round(flops / 1e9, 3), "achieved_gflops": round(flops * median / 1e9, 1)}


def training_rate(config: TrainConfig, source: TransitionDataset, steps: float) -> float:
    """Median steps/s that `train` itself logs (prefetched sampling, checkpoint at the end)."""
    steps = max(40, int(steps) // 20 * 20)
    rates = []
    with tempfile.TemporaryDirectory() as workdir:
        train(replace(config, steps=steps, log_every=20, checkpoint_every=steps), source, workdir,
              on_metrics=lambda step, m: rates.append(m["steps_per_s"]))
    return round(float(np.median(rates[1:])), 2)  # the first window holds the warm-up


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="small")
    parser.add_argument("--batch-size", type=int, default=64)
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("--algos", default=",".join(ALGORITHMS))
    args = parser.parse_args()
    source, peak = random_dataset(), peak_gflops()
    net = TrainConfig(preset=args.preset).network
    out = {"preset": args.preset, "batch_size": args.batch_size, "image_size": net.image_size, "stem": net.stem,
           "stored_image_size": STORED_SIZE, "channels": list(net.channels), "blocks": list(net.blocks),
           "device": f"{jax.devices()[0].platform} ({platform.machine()}, {peak['cores']} cores)",
           "jax": jax.__version__, "peak_gflops": peak, "load_average_before": os.getloadavg()[0], "algos": {}}
    runs = [(algo, TrainConfig(algo=algo, preset=args.preset, batch_size=args.batch_size))
            for algo in args.algos.split(",")]
    if "iql" in args.algos:  # what the augmentations cost
        runs.append(("iql_no_augmentation", TrainConfig(algo="iql", preset=args.preset, batch_size=args.batch_size,
                                                        augment=AugmentConfig.off())))
        runs.append(("iql_separate_encoders", TrainConfig(algo="iql", preset=args.preset, batch_size=args.batch_size,
                                                          encoders="separate")))
    for name, config in runs:
        result = bench(config, args.seconds, source)
        result["fraction_of_avx2_peak"] = round(result["achieved_gflops"] / peak["avx2_fma"], 3)
        if "avx512_fma" in peak:
            result["fraction_of_avx512_peak"] = round(result["achieved_gflops"] / peak["avx512_fma"], 3)
        out["algos"][name] = result
    out["load_average_after"] = os.getloadavg()[0]
    out["grad_steps_per_s_median"] = {name: r["grad_steps_per_s"] for name, r in out["algos"].items()}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
