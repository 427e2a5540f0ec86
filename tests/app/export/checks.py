"""Read an export back (pyarrow, h5py, PyAV) and compare every array, frame by frame, with
the store as its own tables hold it, and rewards and dones with what training computes
(load_dataset). Shared by the service, CLI and API tests, so every path is held to the same."""

from __future__ import annotations

import io
import json
from pathlib import Path

import av
import h5py
import numpy as np
import pyarrow.parquet as pq
from PIL import Image
from sqlalchemy import select

from app.db.loading import load_dataset
from app.db.models import Dataset, DatasetEpisode, Episode, Frame, KeyEvent, Step, Vote
from vbt_core.contract import ACTION_FIELDS, CAMERAS
from vbt_core.data.codec import decode_physics
from vbt_core.protocols import PROTOCOLS


def png_pixels(data: bytes) -> np.ndarray:
    """Decoded by Pillow directly, not by our codec, so a codec bug cannot hide itself."""
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


def stored(session, episode_id: int) -> dict:
    """One episode as the store's tables hold it."""
    steps = session.scalars(select(Step).where(Step.episode_id == episode_id).order_by(Step.index)).all()
    frames = session.scalars(select(Frame).where(Frame.episode_id == episode_id).order_by(Frame.index)).all()
    episode = session.get(Episode, episode_id)
    sources = session.scalars(select(Dataset.label_source).join(DatasetEpisode)
                              .where(DatasetEpisode.episode_id == episode_id)).all()
    return {
        "protocol": episode.protocol, "seed": episode.seed, "success": episode.success,
        "label_source": sources[0] if len(set(sources)) == 1 else None,
        "actions": np.array([[getattr(s, f) for f in ACTION_FIELDS] for s in steps], np.float32),
        "terminal": np.array([s.terminal for s in steps]), "truncated": np.array([s.truncated for s in steps]),
        "states": [decode_physics(s.physics) for s in steps],
        "ee_pos": np.array([[f.ee_x, f.ee_y, f.ee_z] for f in frames], np.float32),
        "gripper_closed": np.array([f.gripper_closed for f in frames], np.float32),
        **{camera: np.stack([png_pixels(getattr(f, camera)) for f in frames]) for camera in CAMERAS},
        "key_events": [(e.step, e.kind) for e in session.scalars(
            select(KeyEvent).where(KeyEvent.episode_id == episode_id).order_by(KeyEvent.step, KeyEvent.id))],
        "votes": [v.success for v in session.scalars(select(Vote).where(Vote.episode_id == episode_id)
                                                    .order_by(Vote.slot))],
    }


def members(session, name: str, split: str) -> list[tuple[int, str]]:
    """(episode id, split) of the dataset's latest version, train first, as exports order them."""
    dataset = session.scalar(select(Dataset).where(Dataset.name == name).order_by(Dataset.version.desc()))
    rows = session.execute(select(DatasetEpisode.episode_id, DatasetEpisode.split)
                           .where(DatasetEpisode.dataset_id == dataset.id)).all()
    rows = [r for r in rows if split in ("all", r.split)]
    return sorted(((r.episode_id, r.split) for r in rows), key=lambda r: (r[1] != "train", r[0]))


def training_targets(session, name: str, split: str) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """{episode id: (rewards, masks)} exactly as training loads them."""
    out = {}
    for part in ("train", "heldout"):
        if split in ("all", part):
            data = load_dataset(session, name, split=part)
            for episode_id in data.episode_ids:
                batch = data.episode(episode_id)
                out[episode_id] = (batch["rewards"], batch["masks"])
    return out


def check_lerobot(root: Path, sessions, name: str = "d", split: str = "all") -> dict:
    """Every frame of a LeRobot v3.0 folder against the store; returns info.json."""
    info = json.loads((root / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 10
    video = info["video_path"] is not None
    data = pq.read_table(sorted((root / "data").glob("chunk-*/file-*.parquet"))).to_pydict()
    episodes = pq.read_table(root / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()
    tasks_file = pq.read_table(root / "meta" / "tasks.parquet")
    assert json.loads(tasks_file.schema.metadata[b"pandas"])["index_columns"] == ["task"]
    tasks = dict(zip(tasks_file["task_index"].to_pylist(), tasks_file["task"].to_pylist()))
    stats = json.loads((root / "meta" / "stats.json").read_text())
    with sessions() as session:
        expected = members(session, name, split)
        targets = training_targets(session, name, split)
        assert [(e["store_episode_id"], e["split"]) for e in episodes] == expected
        assert info["total_episodes"] == len(expected) and info["total_tasks"] == len(tasks)
        assert data["index"] == list(range(info["total_frames"]))  # no gaps
        for index, row in enumerate(episodes):
            truth = stored(session, row["store_episode_id"])
            steps = len(truth["actions"])
            rows = slice(row["dataset_from_index"], row["dataset_to_index"])
            assert row["episode_index"] == index and row["length"] == steps == rows.stop - rows.start
            assert data["episode_index"][rows] == [index] * steps
            assert data["frame_index"][rows] == list(range(steps))
            np.testing.assert_allclose(data["timestamp"][rows], np.arange(steps) / 10, atol=1e-6)
            np.testing.assert_array_equal(np.array(data["action"][rows], np.float32), truth["actions"])
            state = np.concatenate([truth["ee_pos"], truth["gripper_closed"][:, None]], 1)[:-1]
            np.testing.assert_array_equal(np.array(data["observation.state"][rows], np.float32), state)
            rewards, masks = targets[row["store_episode_id"]]
            np.testing.assert_array_equal(np.array(data["next.reward"][rows], np.float32), rewards)
            np.testing.assert_array_equal(data["next.done"][rows], masks == 0)
            label = bool(rewards[-1] > 0)
            assert row["label"] is label and data["next.success"][rows] == [False] * (steps - 1) + [label]
            events = [",".join(k for s, k in truth["key_events"] if s == t) for t in range(steps)]
            assert data["key_event"][rows] == events
            assert [(e["step"], e["kind"]) for e in row["key_events"]] == truth["key_events"]
            assert row["votes"] == truth["votes"] and row["protocol"] == truth["protocol"]
            assert row["label_source"] == truth["label_source"] and row["simulator_success"] is truth["success"]
            task = PROTOCOLS[truth["protocol"]].instruction
            assert task and row["tasks"] == [task] and {tasks[i] for i in data["task_index"][rows]} == {task}
            for camera in CAMERAS:
                key = f"observation.images.{camera}"
                if video:
                    frames = video_frames(root, info, row, key, steps).astype(int)
                    lossless = yuv420p(truth[camera][:-1])
                    error = np.abs(frames - lossless).mean()
                    assert error < 4  # h264's own loss, on top of yuv420p's
                    assert error < np.abs(frames[1:] - lossless[:-1]).mean()  # and each frame is its own
                    assert error < np.abs(frames[:-1] - lossless[1:]).mean()
                else:
                    pixels = np.stack([png_pixels(image["bytes"]) for image in data[key][rows]])
                    np.testing.assert_array_equal(pixels, truth[camera][:-1])
    actions = np.array(data["action"], np.float64)
    assert stats["action"]["count"] == [len(actions)]
    np.testing.assert_allclose(stats["action"]["mean"], actions.mean(0), atol=1e-6)
    np.testing.assert_allclose(stats["action"]["std"], actions.std(0), atol=1e-6)
    np.testing.assert_allclose(stats["action"]["min"], actions.min(0))
    assert np.array(stats["observation.images.wrist"]["mean"]).shape == (3, 1, 1)
    return info


def yuv420p(frames: np.ndarray) -> np.ndarray:
    """The frames as a lossless codec in yuv420p would give them back (chroma at half size)."""
    return np.stack([av.VideoFrame.from_ndarray(f, format="rgb24").reformat(format="yuv420p")
                     .to_ndarray(format="rgb24") for f in frames]).astype(int)


def video_frames(root: Path, info: dict, row: dict, key: str, steps: int) -> np.ndarray:
    """An episode's frames from its camera's mp4, found as LeRobot finds them: by timestamp."""
    path = root / info["video_path"].format(video_key=key, chunk_index=row[f"videos/{key}/chunk_index"],
                                            file_index=row[f"videos/{key}/file_index"])
    start = row[f"videos/{key}/from_timestamp"]
    assert np.isclose(row[f"videos/{key}/to_timestamp"] - start, steps / info["fps"])
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name == "h264"
        frames = {round(float(f.pts * stream.time_base) * info["fps"]): f.to_ndarray(format="rgb24")
                  for f in container.decode(stream)}
    first = round(start * info["fps"])
    return np.stack([frames[first + t] for t in range(steps)])


def check_robomimic(path: Path, sessions, name: str = "d", split: str = "all") -> None:
    """Every demo of a robomimic HDF5 file against the store."""
    with h5py.File(path, "r") as f, sessions() as session:
        expected = members(session, name, split)
        targets = training_targets(session, name, split)
        data = f["data"]
        env_args = json.loads(data.attrs["env_args"])
        assert env_args["env_name"] == "ShirtGrasp" and env_args["env_kwargs"]["image_height"] == 32
        low, high = data.attrs["action_low"], data.attrs["action_high"]
        demos = [f"demo_{i}" for i in range(len(expected))]
        assert sorted(data.keys()) == sorted(demos)
        masks = {m: [n.decode() for n in f[f"mask/{m}"][()]] for m in ("train", "valid")}
        assert masks == {m: [d for d, (_, s) in zip(demos, expected) if s == part]
                         for m, part in (("train", "train"), ("valid", "heldout"))}
        total = 0
        for demo_name, (episode_id, _) in zip(demos, expected):
            demo = data[demo_name]
            truth = stored(session, episode_id)
            steps = len(truth["actions"])
            total += steps
            assert demo.attrs["num_samples"] == steps and demo.attrs["store_episode_id"] == episode_id
            actions = demo["actions"][()]
            assert actions.min() >= -1 and actions.max() <= 1
            np.testing.assert_allclose((actions + 1) / 2 * (high - low) + low, truth["actions"], atol=1e-6)
            rewards, train_masks = targets[episode_id]
            np.testing.assert_array_equal(demo["rewards"][()], rewards)
            np.testing.assert_array_equal(demo["dones"][()], 1 - train_masks)
            states = demo["states"][()]
            assert len(states) == steps
            for got, want in zip(states, truth["states"]):
                np.testing.assert_array_equal(got, want)
            for key in CAMERAS:
                np.testing.assert_array_equal(demo[f"obs/{key}"][()], truth[key][:-1])
                np.testing.assert_array_equal(demo[f"next_obs/{key}"][()], truth[key][1:])
                assert demo[f"obs/{key}"].is_virtual and demo[f"next_obs/{key}"].is_virtual, "frames stored twice"
            for key in ("ee_pos", "gripper_closed"):
                values = truth[key].reshape(steps + 1, -1)
                np.testing.assert_array_equal(demo[f"obs/{key}"][()], values[:-1])
                np.testing.assert_array_equal(demo[f"next_obs/{key}"][()], values[1:])
            assert [(e["step"], e["kind"]) for e in json.loads(demo.attrs["key_events"])] == truth["key_events"]
            assert json.loads(demo.attrs["votes"]) == truth["votes"]
            assert bool(demo.attrs["label"]) is bool(rewards[-1] > 0)
        assert data.attrs["total"] == total
