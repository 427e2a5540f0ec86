"""Pruning the artifact store of what no row needs: checkpoint tars no checkpoint names (a
trainer killed between its upload and its registration), a run's resume tars once the run
has registered a checkpoint at least as far, and this machine's cached copies of checkpoints
no row names. Exports, study folders and success models are named by their jobs and stay.

An object is taken only once older than the grace period, so that a tar a trainer has just
uploaded, and is about to register, is never taken from under it."""

from __future__ import annotations

import shutil
import time
from dataclasses import dataclass, field
from datetime import datetime, timedelta, timezone
from pathlib import Path

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.artifacts import RUN_TAR, ArtifactStore
from app.db.models import Checkpoint

GRACE = timedelta(hours=1)


@dataclass
class Garbage:
    keys: list[str] = field(default_factory=list)  # in the store
    bytes: int = 0
    cached: list[Path] = field(default_factory=list)  # in this machine's cache
    cached_bytes: int = 0


def find_garbage(session: Session, store: ArtifactStore, grace: timedelta = GRACE) -> Garbage:
    rows = session.execute(select(Checkpoint.artifact, Checkpoint.path, Checkpoint.step)).all()
    named = {artifact for artifact, _, _ in rows if artifact}
    reached: dict[str, int] = {}  # run name -> the furthest step it registered
    for _, path, step in rows:
        reached[Path(path).name] = max(reached.get(Path(path).name, -1), step)
    before = datetime.now(timezone.utc) - grace
    garbage = Garbage()
    for meta in store.objects("checkpoints/") + store.objects("runs/"):
        run = RUN_TAR.fullmatch(meta["key"])
        if meta["modified"] >= before:
            continue
        if (meta["key"].startswith("checkpoints/") and meta["key"].endswith(".tar") and meta["key"] not in named) or (
                run and reached.get(run[1], -1) >= int(run[2])):
            garbage.keys.append(meta["key"])
            garbage.bytes += meta["size"]
    digests = {Path(key).stem for key in named}
    cache = store.cache_dir / "checkpoints"
    # Cached checkpoints no row names, and what a killed process left half made (.part-*).
    leftovers = [*(cache.iterdir() if cache.is_dir() else []), *store.cache_dir.glob(".part-*")]
    for folder in sorted(leftovers):
        if folder.name not in digests and folder.stat().st_mtime < time.time() - grace.total_seconds():
            garbage.cached.append(folder)
            garbage.cached_bytes += sum(f.stat().st_size for f in [folder, *folder.rglob("*")] if f.is_file())
    return garbage


def remove(store: ArtifactStore, garbage: Garbage) -> None:
    store.delete(garbage.keys)
    for path in garbage.cached:
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
