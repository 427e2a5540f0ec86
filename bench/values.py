"""`vbt bench values`: Q/V over one 100-step episode after the first (compiling) call, and
A/B evaluation rollouts per minute, for the default preset on CPU. Prints JSON.

A rollout here is what the evaluation service runs: the policy acting through the episode
runner, every step recorded into a (temporary) SQLite store. The model is trained for 2
steps only, so its terminate flag means nothing: it is held at 0 and every rollout runs the
full step limit, the longest (slowest) evaluation episode there is.

    vbt bench values [--rollouts 3] [--image-size 48]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from app.db.migrate import open_store
from app.db.recorder import EpisodeRecorder
from vbt_core.learn import PolicyActor, TrainConfig, load_model, train
from vbt_core.learn.analysis import PAD_ROWS, batch_values
from vbt_core.protocols.runner import EpisodeRunner
from vbt_core.sim import ShirtGraspEnv, SimConfig


class RandomFrames:
    """Just enough of a data source to create and save a model: random stacked frames."""

    def __init__(self, size: int):
        self.size = size

    def __len__(self) -> int:
        return 1000

    def sample(self, batch_size: int, rng: np.random.Generator) -> dict:
        obs = lambda: {"wrist": rng.integers(0, 255, (batch_size, 4, self.size, self.size, 3), np.uint8),  # noqa: E731
                       "overhead": rng.integers(0, 255, (batch_size, 4, self.size, self.size, 3), np.uint8),
                       "ee_pos": rng.normal(size=(batch_size, 4, 3)).astype(np.float32),
                       "gripper_closed": rng.integers(0, 2, (batch_size, 4)).astype(np.float32)}
        return {"observations": obs(), "next_observations": obs(),
                "actions": rng.uniform(-0.05, 0.05, (batch_size, 5)).astype(np.float32),
                "rewards": np.full(batch_size, -0.01, np.float32), "masks": np.ones(batch_size, np.float32)}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rollouts", type=int, default=3)
    parser.add_argument("--image-size", type=int, default=SimConfig().image_height, help="stored camera size")
    args = parser.parse_args()
    source = RandomFrames(args.image_size)
    with tempfile.TemporaryDirectory() as workdir:
        train(TrainConfig(algo="iql", steps=2, batch_size=8), source, workdir)
        model = load_model(workdir)
    batch = source.sample(PAD_ROWS, np.random.default_rng(0))
    start = time.perf_counter()
    batch_values(model, batch)
    first = time.perf_counter() - start
    times = []
    for _ in range(5):
        start = time.perf_counter()
        batch_values(model, batch)
        times.append(time.perf_counter() - start)
    config = SimConfig(image_height=args.image_size, image_width=args.image_size)
    env = ShirtGraspEnv(config)
    actor = PolicyActor(model)
    actor(env.reset(seed=10_000))  # compile act()
    with tempfile.TemporaryDirectory() as store:
        recorder = EpisodeRecorder(open_store(f"sqlite:///{Path(store) / 'vbt.db'}"), "evaluator")
        runner = EpisodeRunner(env, sink=recorder)
        start, steps = time.perf_counter(), 0
        for seed in range(args.rollouts):
            actor = PolicyActor(model)
            result = runner.run("evaluation", 20_000 + seed, lambda obs, act=actor: replace(act(obs), terminate=0))
            recorder.complete(result)
            steps += result.num_steps
        elapsed = time.perf_counter() - start
    env.close()
    assert steps == args.rollouts * config.max_steps, "every rollout runs to the step limit"
    print(json.dumps({"preset": model.config.preset, "image_size": args.image_size, "episode_steps": PAD_ROWS,
                      "qv_first_call_s": round(first, 3), "qv_episode_ms_median": round(1000 * float(np.median(times)), 1),
                      "qv_goal_ms": 200, "rollouts": args.rollouts, "rollout_steps": config.max_steps,
                      "rollouts_per_minute": round(60 * args.rollouts / elapsed, 2)}))


if __name__ == "__main__":
    main()
