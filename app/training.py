"""Training on a stored dataset: the one path the CLI and the worker share."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from sqlalchemy.orm import Session, sessionmaker

from app.db.loading import load_dataset
from app.db.queries import get_dataset
from vbt_core.learn import TrainConfig, train


def run_dir(data_dir: Path, dataset: str, version: int, config: TrainConfig) -> Path:
    """Where a run's checkpoints and metrics live; the same arguments name the same run, so
    starting it again resumes it."""
    return Path(data_dir) / "runs" / f"{dataset}-v{version}-{config.algo}-{config.preset}-s{config.seed}"


def train_on_dataset(sessions: sessionmaker[Session], data_dir: Path, dataset: str, config: TrainConfig,
                     version: int | None = None, on_metrics: Callable[[int, dict], None] | None = None,
                     progress: bool = False) -> Path:
    """Load the dataset's train split and train (or resume) `config` on it; returns the run dir."""
    with sessions() as session:
        version = get_dataset(session, dataset, version).version
        source = load_dataset(session, dataset, version, split="train")
    workdir = run_dir(data_dir, dataset, version, config)
    train(config, source, workdir, on_metrics=on_metrics, progress=progress)
    return workdir
