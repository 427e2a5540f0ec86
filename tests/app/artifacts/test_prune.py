"""`vbt artifacts prune` on a folder store (VBT_DATA_DIR itself, beside the runs' own folders)
and on a bucket, with the suite's store: it takes what no checkpoint row needs (an
unregistered tar, a finished run's resume tar, cached copies nobody names, half-made
leftovers) past the grace period, and nothing else."""

from __future__ import annotations

import os
import subprocess
import sys
from datetime import timedelta
from pathlib import Path

import pytest
from tests.app.artifacts.test_artifact_store import run_folder

from app.artifacts import ArtifactStore
from app.db.jobs import add_checkpoint
from app.db.migrate import open_store
from app.services.prune import find_garbage, remove
from vbt_core.learn.config import TrainConfig


@pytest.fixture(params=["folder", "s3"])
def setup(request, tmp_path, store_url):
    data_dir = tmp_path / "vbt-data"
    env = {**os.environ, "VBT_DATA_DIR": str(data_dir), "VBT_DATABASE_URL": store_url}
    if request.param == "folder":
        store = ArtifactStore(str(data_dir), data_dir / "cache")
    else:
        s3 = request.getfixturevalue("s3_env")
        env.update(s3)
        store = ArtifactStore(s3["VBT_ARTIFACTS_URL"], data_dir / "cache", s3["VBT_ARTIFACTS_ENDPOINT"])
    return store, open_store(store_url), data_dir, env


def prune(env: dict, *args: str) -> list[str]:
    result = subprocess.run([sys.executable, "-m", "app.cli", "artifacts", "prune", *args], env=env,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    return result.stdout.splitlines()


def test_prune_takes_only_what_no_row_needs(setup):
    store, sessions, data_dir, env = setup
    done = run_folder(data_dir / "runs" / "done-run", 7)  # the trainer's own folder: in a folder store, its root
    registered = store.put_checkpoint(done, 7)
    store.put_run_checkpoint(done, 3)  # its resume tar from before it finished
    running = run_folder(data_dir / "runs" / "running-run", 5)
    store.put_run_checkpoint(running, 5)  # no row yet: still training somewhere
    (running / "checkpoints" / "5" / "extra").write_bytes(b"another step's bytes")
    orphan = store.put_checkpoint(running, 5)  # uploaded, then the trainer died before registering it
    with sessions.begin() as session:
        add_checkpoint(session, None, "shirts", 1, TrainConfig(algo="iql").to_dict(), 7, str(done.resolve()),
                       registered)
    store.checkpoint_dir(registered)
    cached_orphan = store.checkpoint_dir(orphan)
    half_made = data_dir / "cache" / "checkpoints" / ".part-killed"
    half_made.mkdir()
    expected = {f"store  {orphan}", "store  runs/done-run/3.tar", f"cache  {cached_orphan}", f"cache  {half_made}"}

    assert prune(env, "--dry-run")[-1].startswith("Would delete 0 object(s)"), "all of it inside the grace period"
    listed = prune(env, "--dry-run", "--grace-hours", "0")
    assert set(listed[:-1]) == expected and listed[-1].startswith("Would delete 2 object(s)")
    assert store.exists(orphan) and cached_orphan.is_dir(), "a dry run deletes nothing"

    assert set(prune(env, "--grace-hours", "0")[:-1]) == expected
    assert not store.exists(orphan) and not store.exists("runs/done-run/3.tar")
    assert not cached_orphan.exists() and not half_made.exists()
    assert store.exists(registered) and store.exists("runs/running-run/5.tar")
    assert (store.checkpoint_dir(registered) / "checkpoints" / "7" / "meta" / "metadata").read_bytes() == b'{"step": 7}'
    assert (done / "checkpoints" / "7" / "meta" / "metadata").is_file(), "a run's own folder is not the store's"
    assert (running / "checkpoints" / "5" / "extra").is_file()
    assert prune(env, "--grace-hours", "0")[-1].startswith("Deleted 0 object(s)")


def test_a_tar_registered_after_the_listing_is_kept(setup):
    """A re-run job whose checkpoint has the same bytes reuses the orphan's object: registered
    between the pruner's listing and its delete, the tar stays."""
    store, sessions, data_dir, _ = setup
    run = run_folder(data_dir / "runs" / "rerun", 7)
    orphan = store.put_checkpoint(run, 7)
    with sessions() as session:
        garbage = find_garbage(session, store, timedelta(0))
    assert orphan in garbage.keys
    with sessions.begin() as session:
        add_checkpoint(session, None, "shirts", 1, TrainConfig(algo="iql").to_dict(), 7, str(run.resolve()), orphan)
    with sessions() as session:
        assert orphan not in remove(session, store, garbage).keys
    assert store.exists(orphan)


def test_prune_refuses_a_negative_grace(setup):
    _, _, _, env = setup
    result = subprocess.run([sys.executable, "-m", "app.cli", "artifacts", "prune", "--grace-hours", "-1"], env=env,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode != 0 and "--grace-hours" in result.stderr
