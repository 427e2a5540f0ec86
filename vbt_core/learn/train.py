"""The training loop: sample, update, log, checkpoint; resumes exactly.

    agent = train(TrainConfig(algo="iql", steps=10_000), source, "runs/iql-0")

Called again on the same workdir, it continues from the latest checkpoint with the same
parameters, Adam state, JAX key and data-sampler state, so an interrupted run ends where an
uninterrupted one would. Metrics go to <workdir>/metrics.jsonl (one JSON object a line) and
to `on_metrics(step, metrics)` every `log_every` steps; `on_checkpoint(step)` hears of each
checkpoint once it is on disk (the app copies it to its artifact store).
"""

from __future__ import annotations

import json
import time
from collections import deque
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path

import jax
import numpy as np
from tqdm import tqdm

from vbt_core.learn.agent import Agent, create_agent
from vbt_core.learn.algorithms import ALGORITHMS
from vbt_core.learn.allocator import keep_freed_memory
from vbt_core.learn.checkpoint import Checkpoints
from vbt_core.learn.config import TrainConfig
from vbt_core.learn.prefetch import Prefetch
from vbt_core.learn.source import DataSource, at_image_size, check_batch, observation_spec

MetricsCallback = Callable[[int, dict], None]


def train(config: TrainConfig, source: DataSource, workdir: str | Path, *,
          on_metrics: MetricsCallback | None = None, progress: bool = False,
          on_checkpoint: Callable[[int], None] | None = None) -> Agent:
    """Train `config.algo` on `source` up to `config.steps`, checkpointing into `workdir`."""
    if len(source) < 1:
        raise ValueError("source: has no transitions")
    keep_freed_memory()
    source = at_image_size(source, config.network.image_size)
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    checkpoints = Checkpoints(workdir, keep=config.keep_checkpoints)
    rng = np.random.default_rng(config.seed)
    start = checkpoints.latest_step() or 0
    if start > config.steps:  # its checkpoint at config.steps may be pruned: never hand back a longer run
        checkpoints.close()
        raise ValueError(f"steps: {workdir} holds a run trained to {start} steps, past the {config.steps} "
                         f"asked for; ask for {start} or more, or use a new workdir")
    if start:
        agent, meta = checkpoints.restore(start)
        check_resumable(config, TrainConfig.from_dict(meta["config"]))
        spec = meta["spec"]
        rng.bit_generator.state = meta["sampler"]
    else:
        probe = source.sample(1, np.random.default_rng(config.seed + 1))  # leaves `rng` untouched
        check_batch(probe)
        spec = observation_spec(probe["observations"])
        agent = create_agent(config, spec)
    env = getattr(source, "spec", None)  # the contract the data was recorded under, if known
    log = MetricsLog(workdir / "metrics.jsonl", up_to=start)
    update, static = ALGORITHMS[config.algo].update, config.learning_part()  # runs of any length share compiles
    bar = tqdm(total=config.steps, initial=start, disable=not progress, desc=config.algo, unit="step")
    clock, last, in_flight = time.perf_counter(), start, deque()
    batches = Prefetch(source, config.batch_size, rng, count=max(0, config.steps - start))
    try:
        for step in range(start + 1, config.steps + 1):
            batch, sampler = batches.next()
            agent, metrics = update(agent, batch, config=static)
            # Dispatch runs ahead of the device; two steps in flight let the next batch's
            # augmentation overlap this gradient, more would only pile batches up in memory.
            in_flight.append(metrics)
            if len(in_flight) > 2:
                jax.block_until_ready(in_flight.popleft())
            bar.update()
            if step % config.log_every == 0 or step == config.steps:
                now = time.perf_counter()
                record = {k: float(v) for k, v in jax.device_get(metrics).items()}
                record["steps_per_s"] = (step - last) / (now - clock)
                clock, last = now, step
                log.write(step, record)
                bar.set_postfix({k: f"{v:.3g}" for k, v in record.items() if k.endswith("loss")})
                if on_metrics is not None:
                    on_metrics(step, record)
            if step % config.checkpoint_every == 0 or step == config.steps:
                checkpoints.save(step, agent, {"config": config.to_dict(), "spec": spec, "step": step,
                                               "sampler": sampler, "env": env and env.to_dict()})
                if on_checkpoint is not None:
                    on_checkpoint(step)
    finally:
        batches.close()
        bar.close()
        checkpoints.close()
    return agent


def check_resumable(config: TrainConfig, saved: TrainConfig) -> None:
    ours, theirs = config.learning_part(), saved.learning_part()
    changed = [f.name for f in fields(TrainConfig) if getattr(ours, f.name) != getattr(theirs, f.name)]
    if changed:
        raise ValueError(f"config: {changed} differ from the checkpoint's; resume with the same "
                         f"values or use a new workdir")


class MetricsLog:
    """Append-only JSON lines; on resume, lines past the restored step are dropped."""

    def __init__(self, path: Path, up_to: int):
        self.path = path
        if path.exists():
            kept = [line for line in path.read_text().splitlines() if json.loads(line)["step"] <= up_to]
            path.write_text("".join(line + "\n" for line in kept))

    def write(self, step: int, record: dict) -> None:
        with self.path.open("a") as f:
            f.write(json.dumps({"step": step, **record}) + "\n")


def read_metrics(workdir: str | Path) -> list[dict]:
    path = Path(workdir) / "metrics.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []
