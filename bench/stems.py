"""Does the `small` preset's patch stem learn as well as ResNet's 3x3 conv stem? Prints JSON.

Scripted VBT episodes go into a fresh SQLite store, then a dataset with a held-out split.
BC and IQL train on the train split with each stem and several seeds; the figure is the
mean log-likelihood of the held-out episodes' actions under the trained policy (higher is
better), beside the same on training transitions. `grad_steps_per_s` is each run's own rate.
`iql_update_steps_per_s` compares the stems' speed where this shared machine's drift cannot
bias it: their IQL updates alternate in 20-step windows in one process (median, best).

    vbt bench stems [--episodes 25] [--steps 1500] [--seeds 2]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import jax
import numpy as np

from app.services.collection import collect_scripted
from app.db.datasets import create_dataset
from app.db.loading import load_dataset
from app.db.migrate import open_store
from vbt_core.learn import ALGORITHMS, NetConfig, TrainConfig, load_model, train
from vbt_core.learn.agent import create_agent
from vbt_core.learn.source import at_image_size, observation_spec
from vbt_core.sim import ShirtGraspEnv, SimConfig


def mean_log_prob(model, data, chunk: int = 128) -> float:
    batches = (data.batch(np.arange(i, min(i + chunk, len(data)))) for i in range(0, len(data), chunk))
    values = np.concatenate([model.log_prob(b["observations"], b["actions"]) for b in batches])
    return round(float(values.mean()), 3)


def interleaved_rates(data, windows: int = 12, steps: int = 20) -> dict:
    """IQL updates of each stem on one batch, alternating windows; steps/s (median, best)."""
    configs = {stem: TrainConfig(algo="iql", net=NetConfig(stem=stem)) for stem in ("conv", "patch")}
    data = at_image_size(data, configs["conv"].network.image_size)
    batch = jax.device_put(data.sample(64, np.random.default_rng(0)))
    agents = {stem: create_agent(c, observation_spec(batch["observations"])) for stem, c in configs.items()}
    rates = {stem: [] for stem in configs}
    for window in range(windows + 1):
        for stem, config in configs.items():
            start = time.perf_counter()
            for _ in range(steps):
                agents[stem], metrics = ALGORITHMS["iql"].update(agents[stem], batch, config.learning_part())
            jax.block_until_ready(metrics)
            if window:  # the first window compiles
                rates[stem].append(steps / (time.perf_counter() - start))
    return {stem: [round(float(np.median(r)), 1), round(max(r), 1)] for stem, r in rates.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=25)
    parser.add_argument("--steps", type=int, default=1500)
    parser.add_argument("--seeds", type=int, default=2)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        sessions = open_store(f"sqlite:///{Path(tmp) / 'stems.db'}")
        env = ShirtGraspEnv(SimConfig())
        total = sum(result.num_steps for _, result in collect_scripted(sessions, env, "vbt", range(args.episodes)))
        env.close()
        with sessions.begin() as session:
            create_dataset(session, "stems", {"vbt": 1.0}, int(0.9 * total), holdout=0.3)
        with sessions() as session:
            train_split, heldout = load_dataset(session, "stems"), load_dataset(session, "stems", split="heldout")
        speed = interleaved_rates(train_split)
        runs = {}
        for algo in ("bc", "iql"):
            for stem in ("conv", "patch"):
                for seed in range(args.seeds):
                    config = TrainConfig(algo=algo, steps=args.steps, seed=seed, net=NetConfig(stem=stem),
                                         log_every=100, checkpoint_every=args.steps)
                    workdir = Path(tmp) / f"{algo}-{stem}-{seed}"
                    rates = []
                    train(config, train_split, workdir, on_metrics=lambda step, m: rates.append(m["steps_per_s"]))
                    model = load_model(workdir)
                    runs.setdefault(f"{algo}/{stem}", []).append({
                        "seed": seed, "heldout_log_prob": mean_log_prob(model, heldout),
                        "train_log_prob": mean_log_prob(model, train_split),
                        "grad_steps_per_s": round(float(np.median(rates[1:])), 1) if len(rates) > 1 else None})
    summary = {name: round(float(np.mean([r["heldout_log_prob"] for r in rs])), 3) for name, rs in runs.items()}
    print(json.dumps({"episodes": args.episodes, "train_transitions": len(train_split),
                      "heldout_transitions": len(heldout), "steps": args.steps,
                      "heldout_log_prob_mean": summary, "iql_update_steps_per_s": speed, "runs": runs}))


if __name__ == "__main__":
    main()
