"""Opt-in: the real readers open our exports. LeRobot and robomimic pull in torch, so they live
in a side environment: set VBT_EXPORT_READERS_PYTHON to its python (README, "Tests"), e.g.

    python3.11 -m venv /tmp/readers && /tmp/readers/bin/pip install lerobot matplotlib h5py
    /tmp/readers/bin/pip install --no-deps robomimic  # its own deps build egl_probe; the reader needs only h5py
    VBT_EXPORT_READERS_PYTHON=/tmp/readers/bin/python pytest tests/app/export/test_export_readers.py

Each test skips when the variable is unset or its python lacks the package."""

from __future__ import annotations

import json
import os
import subprocess

import numpy as np
import pytest

from app.services.export import ExportRequest, write_export
from tests.app.export.checks import members, stored
from vbt_core.data import lerobot

READERS_PYTHON = os.environ.get("VBT_EXPORT_READERS_PYTHON")
pytestmark = pytest.mark.skipif(not READERS_PYTHON, reason="set VBT_EXPORT_READERS_PYTHON to a python with "
                                                           "lerobot and robomimic")

LEROBOT = """
import json, sys, torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
root, backend = sys.argv[1], sys.argv[2]
ds = LeRobotDataset("vbt/d", root=root, video_backend=backend, delta_timestamps={"action": [0.0, 0.1]})
item = ds[1]
last = ds[len(ds) - 1]
batch = next(iter(torch.utils.data.DataLoader(ds, batch_size=8)))
from importlib.metadata import version
print(json.dumps({"version": version("lerobot"), "frames": len(ds), "episodes": ds.num_episodes,
                  "action": item["action"].tolist(), "wrist": (item["observation.images.wrist"] * 255).tolist(),
                  "task": item["task"], "batch": list(batch["observation.images.overhead"].shape),
                  "reward": float(item["next.reward"]), "last_action": last["action"][0].tolist()}))
"""

ROBOMIMIC = """
import json, sys
import robomimic.utils.obs_utils as ObsUtils
from robomimic.utils.dataset import SequenceDataset
from importlib.metadata import version
ObsUtils.initialize_obs_utils_with_obs_specs({"obs": {"low_dim": ["ee_pos", "gripper_closed"],
                                                      "rgb": ["wrist", "overhead"]}})
out = {"version": version("robomimic")}
for key in ("train", "valid"):
    ds = SequenceDataset(hdf5_path=sys.argv[1], obs_keys=("wrist", "overhead", "ee_pos", "gripper_closed"),
                         dataset_keys=("actions", "rewards", "dones", "states"), load_next_obs=True, frame_stack=1,
                         seq_length=1, hdf5_cache_mode="low_dim", filter_by_attribute=key)
    item = ds[0]
    out[key] = {"samples": len(ds), "actions": item["actions"][0].tolist(), "wrist": item["obs"]["wrist"][0].tolist(),
                "state": len(item["states"][0])}
print(json.dumps(out))
"""


def need(module: str) -> None:
    if subprocess.run([READERS_PYTHON, "-c", f"import {module}"], capture_output=True).returncode:
        pytest.skip(f"{READERS_PYTHON} cannot import {module}")


def run_reader(package: str, script: str, *args: str) -> dict:
    """The JSON `script` prints, run by the readers' python."""
    need(package)
    done = subprocess.run([READERS_PYTHON, "-c", script, *args], capture_output=True, text=True, timeout=600,
                          env={**os.environ, "HF_HUB_OFFLINE": "1"})
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("video, rolled, backend", [(False, False, "pyav"), (True, False, "pyav"), (True, True, "pyav"),
                                                    (True, False, "torchcodec")])
def test_lerobot_dataset_opens_the_export(sessions, tmp_path, monkeypatch, video, rolled, backend):
    if backend == "torchcodec":  # its wheels load the system's FFmpeg libraries (Debian: libavcodec59 and co.)
        need("torchcodec.decoders")
    if rolled:  # a new data and video file for each episode, as a large dataset gets them
        monkeypatch.setattr(lerobot, "DATA_FILE_MB", 0)
        monkeypatch.setattr(lerobot, "VIDEO_FILE_MB", 0)
    write_export(sessions, ExportRequest("d", "lerobot", video=video), tmp_path / "d")
    got = run_reader("lerobot", LEROBOT, str(tmp_path / "d"), backend)
    with sessions() as session:
        rows = members(session, "d", "all")
        first = stored(session, rows[0][0])
        frames = sum(len(stored(session, i)["actions"]) for i, _ in rows)
    assert got["frames"] == frames and got["episodes"] == len(rows)
    np.testing.assert_allclose(got["action"][0], first["actions"][1], atol=1e-6)  # frame 1 of episode 0
    np.testing.assert_allclose(got["action"][1], first["actions"][2], atol=1e-6)  # and the one 0.1 s later
    wrist = np.transpose(np.array(got["wrist"]), (1, 2, 0))
    assert np.abs(wrist - first["wrist"][1]).mean() < (8 if video else 1e-3)
    assert got["task"].startswith("Miss a grasp") and got["batch"] == [8, 3, 32, 32]
    assert got["reward"] == pytest.approx(-0.01)
    with sessions() as session:
        final = stored(session, rows[-1][0])
    np.testing.assert_allclose(got["last_action"], final["actions"][-1], atol=1e-6)


def test_robomimic_sequence_dataset_opens_the_export(sessions, tmp_path):
    write_export(sessions, ExportRequest("d", "robomimic"), tmp_path / "d.hdf5")
    got = run_reader("robomimic", ROBOMIMIC, str(tmp_path / "d.hdf5"))
    with sessions() as session:
        rows = members(session, "d", "all")
        episodes = {i: stored(session, i) for i, _ in rows}
    for key, split in (("train", "train"), ("valid", "heldout")):
        ids = [i for i, s in rows if s == split]
        first = episodes[ids[0]]
        assert got[key]["samples"] == sum(len(episodes[i]["actions"]) for i in ids)
        assert got[key]["state"] == len(first["states"][0])
        np.testing.assert_array_equal(got[key]["wrist"], first["wrist"][0])
        np.testing.assert_allclose(got[key]["actions"][:3], first["actions"][0, :3] / 0.05, atol=1e-6)
