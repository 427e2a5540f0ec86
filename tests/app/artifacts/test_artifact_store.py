"""The artifact store on a local folder and on a real S3-compatible server (moto on loopback):
whole objects, byte ranges, and checkpoints that come back as they went, checked by digest."""

from __future__ import annotations

from pathlib import Path

import obstore
import pytest

from app.artifacts import ArtifactStore, artifact_store


@pytest.fixture(params=["folder", "s3"])
def store(request, tmp_path):
    if request.param == "folder":
        return ArtifactStore(str(tmp_path / "store"), tmp_path / "cache")
    env = request.getfixturevalue("s3_env")
    return ArtifactStore(env["VBT_ARTIFACTS_URL"], tmp_path / "cache", env["VBT_ARTIFACTS_ENDPOINT"])


def run_folder(root: Path, step: int) -> Path:
    """A training workdir whose step folder holds files in nested folders, as orbax's does."""
    for name, data in ((f"checkpoints/{step}/agent/array_metadatas/process_0", b"\x00" * 70_000),
                       (f"checkpoints/{step}/meta/metadata", b'{"step": 7}'),
                       (f"checkpoints/{step}/_CHECKPOINT_METADATA", b"{}"),
                       ("checkpoints/3/agent/stale", b"an older step, not part of step 7's artifact")):
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_bytes(data)
    return root


def test_a_file_goes_in_whole_and_comes_back_in_ranges(store, tmp_path):
    data = bytes(range(256)) * 9000  # 2.3 MB, over one stream chunk
    (tmp_path / "f.bin").write_bytes(data)
    store.put("exports/f.bin", tmp_path / "f.bin")
    assert store.exists("exports/f.bin") and not store.exists("exports/g.bin")
    assert store.size("exports/f.bin") == len(data)
    assert b"".join(store.stream("exports/f.bin")) == data
    assert b"".join(store.stream("exports/f.bin", 1_000_000)) == data[1_000_000:]
    assert b"".join(store.stream("exports/f.bin", 5, 300_005)) == data[5:300_005]
    store.download("exports/f.bin", tmp_path / "out" / "f.bin")
    assert (tmp_path / "out" / "f.bin").read_bytes() == data
    assert not list((tmp_path / "out").glob(".part-*")), "no partial download left behind"


def test_a_checkpoint_comes_back_file_for_file_into_a_cache_named_by_its_digest(store, tmp_path):
    run = run_folder(tmp_path / "run", 7)
    key = store.put_checkpoint(run, 7)
    assert key.startswith("checkpoints/") and key.endswith(".tar")
    assert store.put_checkpoint(run, 7) == key, "the same bytes, the same artifact"
    workdir = store.checkpoint_dir(key)
    assert workdir == tmp_path / "cache" / "checkpoints" / Path(key).stem
    files = {p.relative_to(workdir) for p in workdir.rglob("*") if p.is_file()}
    assert files == {p.relative_to(run) for p in (run / "checkpoints" / "7").rglob("*") if p.is_file()}
    for name in files:
        assert (workdir / name).read_bytes() == (run / name).read_bytes()
    assert store.checkpoint_dir(key) == workdir, "fetched once"


def test_a_checkpoint_whose_bytes_do_not_match_its_digest_is_refused(store, tmp_path):
    key = store.put_checkpoint(run_folder(tmp_path / "run", 7), 7)
    obstore.put(store.store, key, b"not the checkpoint")
    with pytest.raises(ValueError, match="do not match its digest"):
        store.checkpoint_dir(key)
    assert not (tmp_path / "cache" / "checkpoints" / Path(key).stem).exists(), "nothing cached"


def test_the_settings_pick_the_store(tmp_path, monkeypatch):
    monkeypatch.setenv("VBT_DATA_DIR", str(tmp_path / "data"))
    local = artifact_store()
    assert local.url == str(tmp_path / "data") and local.cache_dir == tmp_path / "data" / "cache"
    monkeypatch.setenv("VBT_ARTIFACTS_URL", "ftp://somewhere")
    with pytest.raises(ValueError, match="artifacts_url"):
        artifact_store()
