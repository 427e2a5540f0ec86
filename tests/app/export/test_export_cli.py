"""`vbt export` as a user runs it: a LeRobot folder and a robomimic file that match the store
frame by frame, a progress bar, and bad requests that exit naming the field and write nothing
(those run in-process: the command line's parsing and errors are the same there)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from app.cli import main
from tests.app.export.checks import check_lerobot, check_robomimic
from tests.conftest import server_env


def vbt(store_root, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "app.cli", *args], cwd=store_root,
                          env=server_env(store_root / "vbt-data"), capture_output=True, text=True, timeout=300)


def test_lerobot_folder(store_root, sessions):
    done = vbt(store_root, "export", "d", "--format", "lerobot", "--out", "d-lerobot")
    assert done.returncode == 0, done.stderr
    assert "100%" in done.stderr and "LeRobot dataset v3.0" in done.stdout
    check_lerobot(store_root / "d-lerobot", sessions)


def test_robomimic_file_of_one_split_and_version(store_root, sessions):
    done = vbt(store_root, "export", "d", "--format", "robomimic", "--split", "train", "--version", "1",
               "--out", "exports/d-train.hdf5")
    assert done.returncode == 0, done.stderr
    check_robomimic(store_root / "exports" / "d-train.hdf5", sessions, split="train")


@pytest.mark.parametrize("args, message", [
    (("nope", "--format", "lerobot"), "no dataset 'nope'"),
    (("d", "--format", "lerobot", "--version", "9"), "no dataset 'd' version 9"),
    (("d", "--format", "csv"), "--format: invalid choice: 'csv'"),
    (("d", "--format", "lerobot", "--split", "test"), "--split: invalid choice: 'test'"),
    (("d", "--format", "robomimic", "--video"), "video: only the lerobot format"),
])
def test_bad_requests_exit_naming_the_field(store_root, in_store, capsys, args, message):
    with pytest.raises(SystemExit) as exited:
        main(["export", *args, "--out", str(store_root / "bad")])
    assert exited.value.code != 0 and message in f"{exited.value.code}{capsys.readouterr().err}"
    assert not (store_root / "bad").exists()


def test_an_existing_out_is_never_overwritten(store_root, in_store):
    (store_root / "taken").mkdir()
    (store_root / "taken" / "mine.txt").write_text("keep")
    with pytest.raises(SystemExit, match="out: .* exists already"):
        main(["export", "d", "--format", "lerobot", "--out", str(store_root / "taken")])
    assert [p.name for p in (store_root / "taken").iterdir()] == ["mine.txt"]


@pytest.fixture
def in_store(store_root, monkeypatch):
    for key, value in server_env(store_root / "vbt-data").items():
        if key.startswith("VBT_"):
            monkeypatch.setenv(key, value)
