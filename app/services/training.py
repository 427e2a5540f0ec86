"""Training on a stored dataset: the one path `vbt train` and the worker's train job share,
checkpoint upload and registration included, so a model trained from the shell reaches the
research page and evaluation (on any machine) as one trained by a job does.

The run directory is named by the dataset, its version and the config (`run_dir`), so a job
claimed again after its worker died, or a command run again, resumes from that run's last
checkpoint; with a bucket for the artifact store, each checkpoint is also copied there under
the run's name, so a retry on another machine resumes from the newest. A job's metric records are tagged with the claim's attempt: the records of
attempt 2 start where attempt 1's last checkpoint was, which is how the UI (and the tests)
see a resume."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from sqlalchemy.orm import Session, sessionmaker

from app.artifacts import artifact_store
from app.db.datasets import failure_count
from app.db.jobs import add_checkpoint
from app.db.loading import load_dataset
from app.db.models import Checkpoint, Dataset, Job
from app.db.queries import get_dataset
from vbt_core.learn import TrainConfig, train
from vbt_core.learn.checkpoint import Checkpoints

LOG_POINTS = 50  # metric records per run, at most (and at least every 100 steps)
CHECKPOINTS = 10  # checkpoints per run, at most (and at least every 1000 steps)


def train_config(values: Mapping[str, Any]) -> TrainConfig:
    """The one way to build a TrainConfig from outside (`vbt train`'s flags, an API request):
    the fields given (`net` as a dict), TrainConfig's defaults for the rest, except that the
    log and checkpoint intervals scale with the steps. ValueError naming a bad field."""
    steps = values.get("steps", TrainConfig.steps)
    return TrainConfig.from_dict({"log_every": max(1, min(100, steps // LOG_POINTS)),
                                  "checkpoint_every": max(1, min(1000, steps // CHECKPOINTS)), **values})


def check_trainable(session: Session, dataset: Dataset, config: TrainConfig) -> None:
    """BC is trained only where the paper trains it, on successes; ValueError otherwise."""
    failures = failure_count(session, dataset) if config.algo == "bc" else 0
    if failures:
        raise ValueError(f"algo: BC needs a dataset of successes; {dataset.name} v{dataset.version} holds "
                         f"{failures} episode(s) labelled failure under its label source ({dataset.label_source})")


def run_dir(data_dir: Path, dataset: str, version: int, config: TrainConfig) -> Path:
    """Where a run's checkpoints and metrics live; the same arguments name the same run. A
    config whose learning part or length is not the defaults (another beta, 30,000 steps) gets
    a digest of them in the name, so it never resumes a different run's checkpoints. (Runs of
    any length once shared a directory: a 30,000-step lever resumed the 10,000-step control's
    run and pruned the checkpoint the control had registered.)"""
    name = f"{dataset}-v{version}-{config.algo}-{config.preset}-s{config.seed}"
    learning = {**config.learning_part().to_dict(), "steps": config.steps}
    if learning != TrainConfig(algo=config.algo, preset=config.preset, seed=config.seed).learning_part().to_dict():
        name += "-" + hashlib.sha1(json.dumps(learning, sort_keys=True).encode()).hexdigest()[:8]
    return Path(data_dir) / "runs" / name


def train_on_dataset(sessions: sessionmaker[Session], data_dir: Path, dataset: str, config: TrainConfig,
                     version: int | None = None, on_metrics: Callable[[int, dict], None] | None = None,
                     progress: bool = False, job_id: int | None = None) -> Checkpoint:
    """Train (or resume) `config` on the dataset's train split (default: its latest version) and
    register the run's latest checkpoint, made by `job_id` (None: from the shell)."""
    with sessions() as session:
        found = get_dataset(session, dataset, version)
        check_trainable(session, found, config)
        version = found.version
        source = load_dataset(session, dataset, version, split="train")
    workdir = run_dir(data_dir, dataset, version, config)
    store = artifact_store()
    on_checkpoint = None
    if store.remote:  # a retry on another machine resumes from the bucket, not from step 0
        if not (workdir / "checkpoints").is_dir():
            store.pull_run_checkpoint(workdir)

        def on_checkpoint(step: int) -> None:
            if step < config.steps:  # the last one is uploaded as the checkpoint itself, below
                store.put_run_checkpoint(workdir, step)
    train(config, source, workdir, on_metrics=on_metrics, progress=progress, on_checkpoint=on_checkpoint)
    checkpoints = Checkpoints(workdir, create=False)
    step = checkpoints.latest_step()
    checkpoints.close()
    artifact = store.put_checkpoint(workdir, step)  # whole in the store before it is registered
    with sessions.begin() as session:
        return add_checkpoint(session, job_id, dataset, version, config.to_dict(), step,
                              str(workdir.resolve()), artifact)


def run_train_job(sessions: sessionmaker[Session], data_dir: Path, job: Job,
                  report: Callable[..., None]) -> Checkpoint:
    """Run a claimed train job (params: services.jobs.train_params), passing
    `report(progress=..., metrics=...)` every record so far."""
    config = TrainConfig.from_dict(job.params["config"])
    with sessions() as session:
        kept = [m for m in (session.get(Job, job.id).metrics or []) if m.get("attempt", 0) < job.attempt]
    records: list[dict] = []

    def on_metrics(step: int, record: dict) -> None:
        if not records:  # first record of this attempt: drop what the restored checkpoint undid
            records.extend(m for m in kept if m["step"] < step)
        records.append({"step": step, "attempt": job.attempt, **record})
        report(progress=step / config.steps, metrics=list(records))

    return train_on_dataset(sessions, data_dir, job.params["dataset"], config, version=job.params["version"],
                            on_metrics=on_metrics, job_id=job.id)
