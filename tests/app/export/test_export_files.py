"""The export service writes LeRobot v3.0 and robomimic files that match the store frame by
frame (checks.py), for the whole dataset and for one split, and leaves nothing behind when
it stops half way."""

from __future__ import annotations

import h5py
import numpy as np
import pyarrow.parquet as pq
import pytest

from app.services.export import ExportRequest, write_export
from vbt_core.data import lerobot
from tests.app.export.checks import check_lerobot, check_robomimic, members, stored, training_targets


def test_the_store_holds_what_the_checks_need(sessions):
    with sessions() as session:
        rows = members(session, "d", "all")
        targets = training_targets(session, "d", "all")
        episodes = {episode_id: stored(session, episode_id) for episode_id, _ in rows}
    assert {split for _, split in rows} == {"train", "heldout"}
    assert any(e["truncated"][-1] for e in episodes.values()) and any(e["terminal"][-1] for e in episodes.values())
    assert any(e["key_events"] for e in episodes.values())
    # the label source (the labelers' majority) overturns the simulator on one episode
    assert any(bool(e["success"]) != (targets[i][0][-1] > 0) for i, e in episodes.items())
    assert any(targets[i][0][-1] > 0 for i in episodes)


def test_lerobot_export_matches_the_store(sessions, tmp_path):
    info = check_lerobot(_export(sessions, tmp_path / "d-lerobot", "lerobot"), sessions)
    assert info["video_path"] is None and info["features"]["observation.images.wrist"]["dtype"] == "image"
    assert info["features"]["observation.images.wrist"]["shape"] == [32, 32, 3]
    assert info["features"]["action"]["names"] == ["dx", "dy", "dz", "gripper", "terminate"]
    train = sum(split == "train" for split in _splits(sessions))
    assert info["splits"] == {"train": f"0:{train}", "heldout": f"{train}:{info['total_episodes']}"}


def test_lerobot_video_export_matches_the_store(sessions, tmp_path):
    info = check_lerobot(_export(sessions, tmp_path / "d-video", "lerobot", video=True), sessions)
    feature = info["features"]["observation.images.overhead"]
    assert feature["dtype"] == "video" and feature["info"]["video.codec"] == "h264"
    data = pq.read_schema(next((tmp_path / "d-video" / "data").glob("*/*.parquet")))
    assert "observation.images.overhead" not in data.names  # the frames are in the mp4s only


def test_lerobot_files_roll_over_past_their_size(sessions, tmp_path, monkeypatch):
    monkeypatch.setattr(lerobot, "DATA_FILE_MB", 0)  # every episode past the first starts a new file
    monkeypatch.setattr(lerobot, "VIDEO_FILE_MB", 0)
    root = _export(sessions, tmp_path / "rolled", "lerobot", video=True)
    info = check_lerobot(root, sessions)
    episodes = pq.read_table(root / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()
    assert [e["data/file_index"] for e in episodes] == list(range(info["total_episodes"]))
    assert [e["videos/observation.images.wrist/from_timestamp"] for e in episodes] == [0.0] * len(episodes)
    assert len(list((root / "data" / "chunk-000").iterdir())) == info["total_episodes"]


def test_robomimic_export_matches_the_store(sessions, tmp_path):
    check_robomimic(_export(sessions, tmp_path / "d.hdf5", "robomimic"), sessions)


@pytest.mark.parametrize("split", ["train", "heldout"])
def test_one_split_holds_only_its_episodes(sessions, tmp_path, split):
    info = check_lerobot(_export(sessions, tmp_path / "lerobot", "lerobot", split), sessions, split=split)
    assert list(info["splits"]) == [split]
    check_robomimic(_export(sessions, tmp_path / "d.hdf5", "robomimic", split), sessions, split=split)


def test_an_export_stopped_half_way_leaves_nothing(sessions, tmp_path):
    def stop(steps):
        raise KeyboardInterrupt

    for fmt, dest in (("lerobot", tmp_path / "lerobot"), ("robomimic", tmp_path / "d.hdf5")):
        with pytest.raises(KeyboardInterrupt):
            write_export(sessions, ExportRequest("d", fmt), dest, progress=stop)
    assert list(tmp_path.iterdir()) == []


def test_actions_are_scaled_from_the_contract(sessions, tmp_path):
    with h5py.File(_export(sessions, tmp_path / "d.hdf5", "robomimic"), "r") as f:
        np.testing.assert_array_equal(f["data"].attrs["action_low"], [-0.05, -0.05, -0.05, 0, 0])
        np.testing.assert_array_equal(f["data"].attrs["action_high"], [0.05, 0.05, 0.05, 1, 1])
        gripper = f["data/demo_0/actions"][()][:, 3]
        assert set(np.unique(gripper)) <= {-1.0, 1.0}


def _splits(sessions) -> list[str]:
    with sessions() as session:
        return [split for _, split in members(session, "d", "all")]


def _export(sessions, dest, fmt, split="all", video=False):
    write_export(sessions, ExportRequest("d", fmt, split, video=video), dest)
    return dest
