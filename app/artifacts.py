"""The artifact store: checkpoints, exports, study folders and success models by key, in a local folder (default: VBT_DATA_DIR itself, today's layout) or an S3-compatible bucket
(VBT_ARTIFACTS_URL=s3://bucket/prefix, VBT_ARTIFACTS_ENDPOINT for MinIO and the like;
credentials from the usual AWS_* variables). Processes that share no disk meet here and in the
database; VBT_DATA_DIR is then a cache.

obstore does the talking: a put is atomic (one PUT, or a multipart upload that appears whole
at its completion; a local put writes a temporary file and renames it), so an object is
either all there or not there. A checkpoint is an uncompressed tar of orbax's step folder,
named by its SHA-256: uploaded first, registered after, downloaded into a cache folder keyed
by the digest and checked against it."""

from __future__ import annotations

import hashlib
import os
import re
import tarfile
import tempfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

import obstore
from obstore.store import LocalStore, from_url

from app.settings import Settings, get_settings

CHUNK = 1 << 20
RUN_TAR = re.compile(r"runs/([^/]+)/(\d+)\.tar")  # a run's resume tars; in a folder store, its own files sit beside


class ArtifactStore:
    def __init__(self, url: str, cache_dir: Path, endpoint: str | None = None):
        self.url = url
        self.cache_dir = Path(cache_dir)
        if url.startswith("s3://"):
            config = {"endpoint": endpoint} if endpoint else {}
            self.store = from_url(url, config=config, client_options={"allow_http": bool(
                endpoint and endpoint.startswith("http://"))})
        elif url.startswith("file://") or "://" not in url:
            folder = Path(url.removeprefix("file://")).absolute()
            folder.mkdir(parents=True, exist_ok=True)
            self.store = LocalStore(folder)
        else:
            raise ValueError(f"artifacts_url: expected a folder, file:///folder or s3://bucket/prefix, got {url!r}")

    def put(self, key: str, source: Path | bytes) -> None:
        """Upload a file (or bytes) whole as `key` (never visible half-written)."""
        obstore.put(self.store, key, source if isinstance(source, bytes) else Path(source))

    def exists(self, key: str) -> bool:
        try:
            obstore.head(self.store, key)
        except FileNotFoundError:
            return False
        return True

    def size(self, key: str) -> int:
        return obstore.head(self.store, key)["size"]

    def stream(self, key: str, start: int = 0, end: int | None = None) -> Iterator[bytes]:
        """The bytes of `key` from `start` to `end` (exclusive; None: the end), in chunks."""
        options = {"range": (start, end if end is not None else self.size(key))} if start or end else None
        yield from (bytes(chunk) for chunk in obstore.get(self.store, key, options=options).stream(CHUNK))

    def download(self, key: str, path: Path) -> None:
        """`key` into `path`, which appears only once whole."""
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.parent, prefix=".part-", delete=False) as out:
            try:
                for chunk in self.stream(key):
                    out.write(chunk)
            except BaseException:
                os.unlink(out.name)
                raise
        os.replace(out.name, path)

    def read(self, key: str) -> bytes | None:
        """The whole (small) object, or None if there is none."""
        try:
            return bytes(obstore.get(self.store, key).bytes())
        except FileNotFoundError:
            return None

    def objects(self, prefix: str) -> list[dict]:
        """Every object under `prefix`: {"key", "size", "modified"} (an aware datetime)."""
        return [{"key": m["path"], "size": m["size"], "modified": m["last_modified"]}
                for chunk in obstore.list(self.store, prefix) for m in chunk]

    def delete(self, keys: list[str]) -> None:
        if keys:
            obstore.delete(self.store, keys)

    # Folders (a study's) ----------------------------------------------------------------------

    def push_folder(self, folder: Path, prefix: str, names: Iterable[str]) -> None:
        """Upload the files `names` of `folder` that exist, each whole, as prefix/name."""
        for name in names:
            if (Path(folder) / name).is_file():
                self.put(f"{prefix}/{name}", Path(folder) / name)

    def pull_folder(self, prefix: str, folder: Path, names: Iterable[str]) -> None:
        """Download the objects prefix/name missing from `folder` (a study another machine began)."""
        for name in names:
            if not (Path(folder) / name).exists() and self.exists(f"{prefix}/{name}"):
                self.download(f"{prefix}/{name}", Path(folder) / name)

    # Checkpoints ------------------------------------------------------------------------------

    @property
    def remote(self) -> bool:
        """A bucket, not this machine's disk: worth copying a run's progress to."""
        return self.url.startswith("s3://")

    def put_checkpoint(self, workdir: Path, step: int) -> str:
        """Upload the orbax step folder `workdir`/checkpoints/`step` as one tar named by its
        digest; its key."""
        with self._packed(workdir, step) as packed:
            key = f"checkpoints/{file_digest(packed)}.tar"
            if not self.exists(key):
                self.put(key, packed)
        return key

    def checkpoint_dir(self, key: str) -> Path:
        """A local workdir holding the checkpoint `key` (as load_model reads it), downloaded
        into the cache once and checked against the digest its key names."""
        digest = Path(key).stem
        target = self.cache_dir / "checkpoints" / digest
        if not target.is_dir():
            self._unpack(key, target, digest)
        return target

    def put_run_checkpoint(self, workdir: Path, step: int) -> None:
        """Keep the run's checkpoint at `step` as its newest in the store
        (runs/<run>/<step>.tar), so that a worker on another machine resumes it; older ones go."""
        prefix = f"runs/{Path(workdir).name}/"
        with self._packed(workdir, step) as packed:
            self.put(f"{prefix}{step}.tar", packed)
        self.delete([key for key in self._run_tars(prefix) if key != f"{prefix}{step}.tar"])

    def pull_run_checkpoint(self, workdir: Path) -> int | None:
        """Into `workdir`, which has no checkpoints, the run's newest one from the store; its
        step, or None when the store has none."""
        prefix = f"runs/{Path(workdir).name}/"
        steps = [int(Path(key).stem) for key in self._run_tars(prefix)]
        if not steps:
            return None
        self._unpack(f"{prefix}{max(steps)}.tar", Path(workdir) / "checkpoints" / str(max(steps)), None,
                     inner=f"checkpoints/{max(steps)}")
        return max(steps)

    def _run_tars(self, prefix: str) -> list[str]:
        return [m["key"] for m in self.objects(prefix) if RUN_TAR.fullmatch(m["key"])]

    @contextmanager
    def _packed(self, workdir: Path, step: int) -> Iterator[Path]:
        """The step folder as a temporary uncompressed tar (arcname checkpoints/<step>)."""
        self.cache_dir.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=self.cache_dir, prefix=".part-") as tmp:
            packed = Path(tmp) / "checkpoint.tar"
            with tarfile.open(packed, "w") as tar:
                tar.add(Path(workdir) / "checkpoints" / str(step), arcname=f"checkpoints/{step}")
            yield packed

    def _unpack(self, key: str, target: Path, digest: str | None, inner: str = "") -> None:
        """The tar `key` (checked against `digest` if given), its folder `inner` (default: all of
        it) at `target`, which appears only once whole."""
        target.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=target.parent, prefix=".part-") as tmp:
            packed = Path(tmp) / "checkpoint.tar"
            self.download(key, packed)
            if digest is not None and file_digest(packed) != digest:
                raise ValueError(f"checkpoint {key}: its bytes do not match its digest")
            with tarfile.open(packed) as tar:
                tar.extractall(Path(tmp) / "unpacked", filter="data")
            try:
                os.rename(Path(tmp) / "unpacked" / inner, target)  # another process may have won: the same
            except OSError:
                if not target.is_dir():
                    raise


def file_digest(path: Path) -> str:
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def artifact_store(settings: Settings | None = None) -> ArtifactStore:
    settings = settings or get_settings()
    return ArtifactStore(settings.artifacts_url or str(settings.data_dir), settings.data_dir / "cache",
                         settings.artifacts_endpoint or None)


def checkpoint_workdir(checkpoint) -> Path:
    """Where load_model reads a Checkpoint row from: its artifact, fetched into this process's
    cache; a row made before the store, its run directory."""
    return artifact_store().checkpoint_dir(checkpoint.artifact) if checkpoint.artifact else Path(checkpoint.path)
