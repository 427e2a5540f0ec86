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
    keys: dict[str, int] = field(default_factory=dict)  # in the store: key -> bytes
    cached: dict[Path, int] = field(default_factory=dict)  # in this machine's cache: path -> bytes


def _needed(session: Session) -> tuple[set[str], set[str], dict[str, int]]:
    """The artifacts checkpoint rows name, their digests (the cache's folder names), and the
    furthest step each run registered."""
    rows = session.execute(select(Checkpoint.artifact, Checkpoint.path, Checkpoint.step)).all()
    reached: dict[str, int] = {}
    for _, path, step in rows:
        reached[Path(path).name] = max(reached.get(Path(path).name, -1), step)
    named = {artifact for artifact, _, _ in rows if artifact}
    return named, {Path(key).stem for key in named}, reached


def _unneeded(key: str, named: set[str], reached: dict[str, int]) -> bool:
    run = RUN_TAR.fullmatch(key)
    return ((key.startswith("checkpoints/") and key.endswith(".tar") and key not in named)
            or bool(run and reached.get(run[1], -1) >= int(run[2])))


def _last_touched(path: Path) -> float:
    """The newest mtime in a folder's tree: a download in progress keeps its file's fresh."""
    return max([path.stat().st_mtime, *(f.stat().st_mtime for f in path.rglob("*"))] if path.is_dir()
               else [path.stat().st_mtime])


def find_garbage(session: Session, store: ArtifactStore, grace: timedelta = GRACE) -> Garbage:
    named, digests, reached = _needed(session)
    before = datetime.now(timezone.utc) - grace
    garbage = Garbage()
    for meta in store.objects("checkpoints/") + store.objects("runs/"):
        if meta["modified"] < before and _unneeded(meta["key"], named, reached):
            garbage.keys[meta["key"]] = meta["size"]
    cache = store.cache_dir / "checkpoints"
    # Cached checkpoints no row names, and what a killed process left half made (.part-*).
    leftovers = [*(cache.iterdir() if cache.is_dir() else []), *store.cache_dir.glob(".part-*")]
    for path in sorted(leftovers):
        if path.name not in digests and _last_touched(path) < time.time() - grace.total_seconds():
            garbage.cached[path] = sum(f.stat().st_size for f in [path, *path.rglob("*")] if f.is_file())
    return garbage


def remove(session: Session, store: ArtifactStore, garbage: Garbage) -> Garbage:
    """Delete `garbage`, asking the rows once more first: a tar found unnamed may have been
    registered since (a re-run job whose checkpoint has the same bytes reuses the object).
    What was deleted."""
    named, digests, reached = _needed(session)
    garbage = Garbage({k: n for k, n in garbage.keys.items() if _unneeded(k, named, reached)},
                      {p: n for p, n in garbage.cached.items() if p.name not in digests})
    store.delete(list(garbage.keys))
    for path in garbage.cached:
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
    return garbage
