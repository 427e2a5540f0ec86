"""Episode store speed: prints one JSON object.

steps_per_s: steps recorded through EpisodeRecorder, both 96x96 frames PNG-encoded and the
physics state compressed, into a fresh SQLite file. The frames and physics states are real
ones from the simulator, recorded once and replayed in a loop (the sim itself would cap the
rate at its own ~20-60 steps/s). bytes_per_step: the database file (WAL checkpointed) over
the steps in it. load_s / load_transitions_per_s: a dataset of all those steps read back
into a stacked TransitionDataset. sample_transitions_per_s: stacked batches of 256 drawn
from it.

    vbt bench store [--steps 10000]
"""

from __future__ import annotations

import argparse
import json
import os
import sqlite3
import tempfile
import time
from pathlib import Path

import numpy as np

from app.db.datasets import create_dataset
from app.db.loading import load_dataset
from app.db.migrate import open_store
from app.db.recorder import EpisodeRecorder
from vbt_core.protocols.runner import StepRecord
from vbt_core.sim import Action, ShirtGraspEnv, SimConfig

EPISODE_STEPS = 100
BATCH = 256

# Replayed steps follow no protocol: a coverage dataset takes any labelled episode (a VBT or
# Success one only conforming successes).
PROTOCOL = "coverage"

def simulate(config: SimConfig, seeds: int, steps: int) -> tuple[list[dict], list[np.ndarray], float]:
    """Real observations and physics states from a wandering, grasping arm; and sim steps/s."""
    env = ShirtGraspEnv(config)
    rng = np.random.default_rng(0)
    observations, states, elapsed = [], [], 0.0
    try:
        for seed in range(seeds):
            observations.append(env.reset(seed=seed))
            for t in range(steps):
                action = {"dx": float(rng.uniform(-0.03, 0.03)), "dy": float(rng.uniform(-0.03, 0.03)),
                          "dz": -0.03 if t < steps // 2 else 0.03, "gripper": int(t >= steps // 2),
                          "terminate": 0}
                start = time.perf_counter()
                obs = env.step(action)[0]
                elapsed += time.perf_counter() - start
                observations.append(obs)
                states.append(env.get_state().physics)
    finally:
        env.close()
    return observations, states, seeds * steps / elapsed


def record(sessions, config: SimConfig, observations: list[dict], states: list[np.ndarray],
           total_steps: int) -> float:
    rec = EpisodeRecorder(sessions, "scripted")
    action = Action(0.01, 0.0, -0.01, 0, 0)
    info = {"lift_fraction": 0.0, "success": False, "grasped": False}
    start = time.perf_counter()
    for episode in range(total_steps // EPISODE_STEPS):
        rec.start(PROTOCOL, episode, config.to_dict(), observations[0])
        for t in range(EPISODE_STEPS):
            k = (episode * EPISODE_STEPS + t) % len(states)
            last = t == EPISODE_STEPS - 1
            rec.record(StepRecord(t, action, observations[(k + 1) % len(observations)], -0.01, False, last,
                                  info, "failure", (), states[k]))
        rec.finish("complete", success=episode % 2 == 0, lift_fraction=0.0)
    return total_steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10_000, help="steps to write and load back")
    args = parser.parse_args()
    total = max(EPISODE_STEPS, args.steps // EPISODE_STEPS * EPISODE_STEPS)
    config = SimConfig()
    observations, states, sim_steps_per_s = simulate(config, seeds=3, steps=30)

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.db"
        sessions = open_store(f"sqlite:///{path}")
        steps_per_s = record(sessions, config, observations, states, total)
        with sessions.begin() as session:
            create_dataset(session, "bench", {PROTOCOL: 1.0}, total)
        sessions.kw["bind"].dispose()
        with sqlite3.connect(path) as raw:
            raw.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        bytes_per_step = os.path.getsize(path) / total

        sessions = open_store(f"sqlite:///{path}")
        start = time.perf_counter()
        with sessions() as session:
            data = load_dataset(session, "bench")
        load_s = time.perf_counter() - start
        rng = np.random.default_rng(0)
        start = time.perf_counter()
        for _ in range(20):
            data.sample(BATCH, rng)
        sample_per_s = 20 * BATCH / (time.perf_counter() - start)
        sessions.kw["bind"].dispose()

    print(json.dumps({
        "steps_per_s": round(steps_per_s, 1),
        "bytes_per_step": round(bytes_per_step),
        "load_transitions_per_s": round(len(data) / load_s, 1),
        "load_s": round(load_s, 2),
        "load_steps": len(data),
        "load_s_for_10k_steps": round(load_s * 10_000 / len(data), 2),
        "load_s_for_10k_extrapolated": len(data) != 10_000,
        "sample_transitions_per_s": round(sample_per_s, 1),
        "batch_size": BATCH,
        "sim_steps_per_s": round(sim_steps_per_s, 1),
        "frame_size": [config.image_height, config.image_width],
        "dataset_memory_mb": round(data.nbytes / 2**20, 1),
    }))


if __name__ == "__main__":
    main()
