"""The `train` job: train (or resume) a config on a stored dataset, streaming metrics.

The run directory is named by the job's parameters (app.training.run_dir), so a job claimed
again after its worker died resumes from that run's last checkpoint. Each metric record is
tagged with the claim's attempt: the records of attempt 2 start where attempt 1's last
checkpoint was, which is how the UI (and the tests) see a resume."""

from __future__ import annotations

from app.db.jobs import add_checkpoint
from app.db.queries import get_dataset
from app.training import train_on_dataset
from app.worker.context import JobContext
from vbt_core.learn import NetConfig, TrainConfig
from vbt_core.learn.checkpoint import Checkpoints

LOG_POINTS = 50  # metric records per run, at most (and at least every 100 steps)
CHECKPOINTS = 10  # checkpoints per run, at most (and at least every 1000 steps)


def train_config(params: dict) -> TrainConfig:
    """The TrainConfig a job's parameters name; ValueError naming a bad field."""
    steps = int(params["steps"])
    net = params.get("net")
    return TrainConfig(algo=params["algo"], preset=params.get("preset", "small"), steps=steps,
                       seed=int(params.get("seed", 0)), batch_size=int(params.get("batch_size", 64)),
                       net=None if net is None else NetConfig(**{k: tuple(v) if isinstance(v, list) else v
                                                                  for k, v in net.items()}),
                       log_every=max(1, min(100, steps // LOG_POINTS)),
                       checkpoint_every=max(1, min(1000, steps // CHECKPOINTS)))


def run_training(ctx: JobContext) -> None:
    params, job = ctx.job.params, ctx.job
    config = train_config(params)
    with ctx.sessions() as session:
        version = get_dataset(session, params["dataset"], params.get("version")).version
        kept = [m for m in (session.get(type(job), job.id).metrics or []) if m.get("attempt", 0) < job.attempt]
    records: list[dict] = []

    def on_metrics(step: int, record: dict) -> None:
        if not records:  # first record of this attempt: drop what the restored checkpoint undid
            records.extend(m for m in kept if m["step"] < step)
        records.append({"step": step, "attempt": job.attempt, **record})
        ctx.report(progress=step / config.steps, metrics=list(records))

    ctx.check()
    workdir = train_on_dataset(ctx.sessions, ctx.settings.data_dir, params["dataset"], config, version=version,
                               on_metrics=on_metrics)
    checkpoints = Checkpoints(workdir, create=False)
    step = checkpoints.latest_step()
    checkpoints.close()
    with ctx.sessions.begin() as session:
        add_checkpoint(session, job.id, params["dataset"], version, config.algo, config.preset, step,
                       str(workdir.resolve()))

