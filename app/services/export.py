"""Export a dataset version (one split, or all of it) as LeRobot v3.0 or robomimic HDF5.

Episodes are read a few at a time and written as they come (vbt_core.data.lerobot and
.robomimic), so memory does not grow with the dataset. Everything is written to a
`.partial-<pid>-<random>` path beside the destination and renamed into place when complete:
an export that is interrupted (client gone, process killed) leaves only a partial path,
which nothing serves and a later export clears once its process is gone. The API's exports
are jobs (app/worker/export.py): a worker writes each into the artifact store as exports/<file>
(under <data_dir>/exports/ with the default store), one per dataset version, split, format
(and video), so a second request is served the object the first one wrote; datasets never
change, so neither do their exports.
"""

from __future__ import annotations

import os
import secrets
import shutil
import zipfile
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from app.artifacts import ArtifactStore
from app.db.datasets import dataset_members
from app.db.loading import episodes_spec
from app.db.models import SPLITS, Dataset, Episode
from app.db.queries import get_dataset
from app.db.stored_episodes import stored_episodes
from vbt_core.data.lerobot import CODEBASE_VERSION, LeRobotWriter, whole_fps
from vbt_core.data.robomimic import RobomimicWriter
from vbt_core.data.stored_episode import StoredEpisode

# Each format and the version of its layout that we write.
FORMATS = {"lerobot": f"LeRobot dataset {CODEBASE_VERSION}", "robomimic": "robomimic HDF5 (v0.3 layout)"}
EXPORT_SPLITS = (*SPLITS, "all")
Progress = Callable[[int], None]  # called with the steps just written
READ_AHEAD = 2  # episodes read and decoding while the writer writes one


@dataclass(frozen=True)
class ExportRequest:
    name: str
    format: str
    split: str = "all"
    version: int | None = None  # None: the latest
    video: bool = False  # LeRobot only: mp4 per camera instead of embedded PNGs

    def __post_init__(self) -> None:
        if self.format not in FORMATS:
            raise ValueError(f"format: expected one of {', '.join(FORMATS)}, got {self.format!r}")
        if self.split not in EXPORT_SPLITS:
            raise ValueError(f"split: expected one of {', '.join(EXPORT_SPLITS)}, got {self.split!r}")
        if self.video and self.format != "lerobot":
            raise ValueError("video: only the lerobot format stores videos")


@dataclass(frozen=True)
class ExportPlan:
    """What one request exports: the dataset version, its episodes (id -> split) and steps."""

    dataset: Dataset
    splits: dict[int, str]
    labels: dict[int, bool]
    steps: int

    def file_name(self, request: ExportRequest) -> str:
        video = "-video" if request.video else ""
        suffix = "zip" if request.format == "lerobot" else "hdf5"
        return f"{self.dataset.name}-v{self.dataset.version}-{request.split}-{request.format}{video}.{suffix}"


def plan_export(session: Session, request: ExportRequest) -> ExportPlan:
    """LookupError naming the dataset, version or split that has nothing to export."""
    dataset = get_dataset(session, request.name, request.version)
    members = dataset_members(session, dataset, None if request.split == "all" else request.split)
    if not members:
        raise LookupError(f"split: dataset {dataset.name!r} version {dataset.version} has no {request.split} episodes")
    labels = {m["id"]: m["label"] for m in members if m["label"] is not None}
    return ExportPlan(dataset, {m["id"]: m["split"] for m in members}, labels, sum(m["num_steps"] for m in members))


def _fps(configs: list[dict]) -> int:
    """The one frame rate the episodes were recorded at: their control rate."""
    if any("timestep" not in c or "substeps" not in c for c in configs):
        raise ValueError("sim_config: some episodes record no timestep and substeps, so no frame rate")
    rates = {whole_fps(c["timestep"] * c["substeps"]) for c in configs}
    if len(rates) != 1:
        raise ValueError(f"fps: the episodes were recorded at {sorted(rates)} frames per second; LeRobot needs one")
    return rates.pop()


def _write(session: Session, request: ExportRequest, plan: ExportPlan, dest: Path, progress: Progress | None) -> None:
    ids = list(plan.splits)
    spec = episodes_spec(session, ids)
    configs = list(session.scalars(select(Episode.sim_config).where(Episode.id.in_(ids))))
    if request.format == "lerobot":
        writer = LeRobotWriter(dest, spec, _fps(configs), request.video)
    else:
        writer = RobomimicWriter(dest, spec, configs[0])
    episodes = stored_episodes(session, plan.splits, plan.labels, plan.dataset.label_source,
                               physics=request.format == "robomimic")
    if request.format == "robomimic" or request.video:  # these write every frame's pixels
        episodes = _decoded_ahead(episodes)
    for episode in episodes:
        writer.add(episode)
        if progress is not None:
            progress(episode.num_steps)
    writer.close()


def _decoded_ahead(episodes: Iterator[StoredEpisode]) -> Iterator[StoredEpisode]:
    """The episodes with their frames decoded. A reader thread reads each episode and starts
    its frames decoding at once (StoredEpisode.decoding), READ_AHEAD episodes ahead of the
    writer, so the decode threads have the next episode queued while the store is read and
    the writer writes (decoding and HDF5's writes let go of the GIL). Decoding each episode
    only after reading it, one ahead: a 10,000-step robomimic export took 3.12-4.12 s (median
    3.48, 8 runs); this way 2.95-3.78 s (median 3.09), the runs alternating."""
    def read() -> Callable[[], StoredEpisode] | None:
        episode = next(episodes, None)
        return None if episode is None else episode.decoding()

    with ThreadPoolExecutor(1, thread_name_prefix="export-read") as reader:
        pending = deque(reader.submit(read) for _ in range(READ_AHEAD))
        while (decoded := pending.popleft().result()) is not None:
            pending.append(reader.submit(read))
            yield decoded()


def _partial(dest: Path) -> Path:
    return dest.with_name(f".{dest.name}.partial-{os.getpid()}-{secrets.token_hex(4)}")


def _remove(path: Path) -> None:
    if path.is_dir():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


def _clear_abandoned(directory: Path) -> None:
    """Remove partial exports whose process is gone (killed mid-export)."""
    for path in directory.glob(".*.partial-*"):
        pid = path.name.rsplit(".partial-", 1)[1].split("-")[0]
        if not pid.isdigit():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            _remove(path)
        except PermissionError:
            pass  # alive, someone else's


def write_export(sessions: sessionmaker[Session], request: ExportRequest, dest: Path,
                 progress: Progress | None = None) -> ExportPlan:
    """Write the export to `dest` (LeRobot: a folder; robomimic: a file), which must not exist."""
    dest = Path(dest)
    if dest.exists():
        raise ValueError(f"out: {dest} exists already; name a new path")
    with sessions() as session:
        plan = plan_export(session, request)
        dest.parent.mkdir(parents=True, exist_ok=True)
        partial = _partial(dest)
        try:
            _write(session, request, plan, partial, progress)
            partial.rename(dest)
        finally:
            _remove(partial)
    return plan


def export_to_store(sessions: sessionmaker[Session], request: ExportRequest, store: ArtifactStore,
                    progress: Callable[[float], None] | None = None) -> dict:
    """The export as one object, exports/<file name>, in the artifact store (LeRobot's folder
    zipped, stored: its PNGs are compressed already): written in this process's cache, uploaded
    whole, reused when there. {"artifact", "file_name", "bytes", "steps"}."""
    with sessions() as session:
        plan = plan_export(session, request)
        name = plan.file_name(request)
        key = f"exports/{name}"
        if not store.exists(key):
            directory = store.cache_dir / "exports"
            directory.mkdir(parents=True, exist_ok=True)
            _clear_abandoned(directory)
            written = 0

            def count(steps: int) -> None:
                nonlocal written
                written += steps
                if progress is not None:
                    progress(0.9 * written / plan.steps)

            path = directory / name
            partial, folder = _partial(path), _partial(path.with_suffix(""))
            try:
                if request.format == "lerobot":
                    _write(session, request, plan, folder, count)
                    _zip(folder, partial, top=path.stem)
                else:
                    _write(session, request, plan, partial, count)
                store.put(key, partial)
            finally:
                _remove(partial)
                _remove(folder)
    return {"artifact": key, "file_name": name, "bytes": store.size(key), "steps": plan.steps}


def _zip(folder: Path, dest: Path, top: str) -> None:
    with zipfile.ZipFile(dest, "w", compression=zipfile.ZIP_STORED) as archive:
        for path in sorted(p for p in folder.rglob("*") if p.is_file()):
            archive.write(path, f"{top}/{path.relative_to(folder).as_posix()}")
