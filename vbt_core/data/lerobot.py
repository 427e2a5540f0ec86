"""LeRobot dataset v3.0, written episode by episode as LeRobot's own reader expects it
(lerobot/datasets: `LeRobotDatasetMetadata`, `load_nested_dataset`, `get_hf_features_from_features`).

    meta/info.json                          codebase_version "v3.0", fps, features, totals, paths, splits
    meta/stats.json                         statistics over all frames (lerobot_stats.py)
    meta/tasks.parquet                      task strings as the pandas index, column task_index
    meta/episodes/chunk-000/file-000.parquet  one row per episode: length, tasks, where its frames
                                            are (data/..., dataset_from_index/to_index, videos/...),
                                            stats/<feature>/<stat>, and what the store knows
    data/chunk-000/file-000.parquet         one row per step, one row group per episode
    videos/<feature>/chunk-000/file-000.mp4 with `video=True`: one h264 stream per camera

A LeRobot frame is observation t with action t and what that action earned (next.reward,
next.done, next.success), so an episode of T steps is T frames; its final observation stays
in the store (robomimic's next_obs carries it). Images are the `image` dtype: the store's PNG
bytes, embedded as Hugging Face's Image feature stores them ({bytes, path}), never re-encoded.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import av
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from vbt_core.contract import CAMERAS, EnvSpec
from vbt_core.data import lerobot_stats
from vbt_core.data.stored_episode import StoredEpisode

CODEBASE_VERSION = "v3.0"
ROBOT_TYPE = "ur5e"
CHUNKS_SIZE = 1000  # files per chunk folder
DATA_FILE_MB = 100  # a data file past this starts the next one
VIDEO_FILE_MB = 200
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"
VIDEO_CODEC, VIDEO_ENCODER, PIX_FMT = "h264", "libx264", "yuv420p"
# crf 18 is visually lossless; a keyframe every 2 frames keeps random access cheap (as LeRobot's g=2).
VIDEO_OPTIONS = {"crf": "18", "g": "2"}

ACTION, STATE, REWARD, DONE, SUCCESS, KEY_EVENT = ("action", "observation.state", "next.reward", "next.done",
                                                    "next.success", "key_event")
IMAGE_STRUCT = pa.struct([("bytes", pa.binary()), ("path", pa.string())])
# LeRobot adds these to every dataset's features.
INDEX_FEATURES = {"timestamp": "float32", "frame_index": "int64", "episode_index": "int64", "index": "int64",
                  "task_index": "int64"}


def image_key(camera: str) -> str:
    return f"observation.images.{camera}"


def _component_names(key: str, shape: tuple[int, ...]) -> list[str]:
    """Names of a key's entries in observation.state: the key itself, or key.x/.y/.z for a 3-vector."""
    if shape == ():
        return [key]
    return [f"{key}.{'xyz'[i] if shape == (3,) else i}" for i in range(shape[0])]


def state_keys(spec: EnvSpec) -> list[str]:
    """The observation keys concatenated, in contract order, into observation.state."""
    return [key for key, s in spec.observation_spec().items() if s.dtype != "uint8"]


def features(spec: EnvSpec, fps: int, video: bool) -> dict[str, dict]:
    """info.json's features, named and shaped from the contract."""
    actions = spec.action_spec()
    observations = spec.observation_spec()
    state_names = [n for key in state_keys(spec) for n in _component_names(key, observations[key].shape)]
    out = {ACTION: {"dtype": "float32", "shape": [len(actions)], "names": list(actions)},
           STATE: {"dtype": "float32", "shape": [len(state_names)], "names": state_names}}
    for camera in CAMERAS:
        feature = {"dtype": "video" if video else "image", "shape": list(observations[camera].shape),
                   "names": ["height", "width", "channels"]}
        if video:
            feature["info"] = {"video.height": spec.image_height, "video.width": spec.image_width,
                               "video.codec": VIDEO_CODEC, "video.pix_fmt": PIX_FMT, "video.is_depth_map": False,
                               "video.fps": fps, "video.channels": 3, "has_audio": False}
        out[image_key(camera)] = feature
    out[REWARD] = {"dtype": "float32", "shape": [1], "names": None}
    out[DONE] = {"dtype": "bool", "shape": [1], "names": None}
    out[SUCCESS] = {"dtype": "bool", "shape": [1], "names": None}
    out[KEY_EVENT] = {"dtype": "string", "shape": [1], "names": None}
    out.update({key: {"dtype": dtype, "shape": [1], "names": None} for key, dtype in INDEX_FEATURES.items()})
    return out


def _arrow_type(feature: dict) -> pa.DataType:
    if feature["dtype"] == "image":
        return IMAGE_STRUCT
    value = pa.from_numpy_dtype(np.dtype(feature["dtype"])) if feature["dtype"] != "string" else pa.string()
    return value if feature["shape"] == [1] else pa.list_(value, feature["shape"][0])


def _hf_type(feature: dict) -> dict:
    """The feature as `datasets.Features` serialises it into a parquet schema's metadata."""
    if feature["dtype"] == "image":
        return {"_type": "Image"}
    value = {"dtype": feature["dtype"], "_type": "Value"}
    return value if feature["shape"] == [1] else {"feature": value, "length": feature["shape"][0], "_type": "Sequence"}


def data_schema(feats: dict[str, dict]) -> pa.Schema:
    stored = {key: f for key, f in feats.items() if f["dtype"] != "video"}
    hf = {"info": {"features": {key: _hf_type(f) for key, f in stored.items()}}}
    return pa.schema([(key, _arrow_type(f)) for key, f in stored.items()],
                     metadata={"huggingface": json.dumps(hf)})


def _arrow(column, type_: pa.DataType) -> pa.Array:
    if isinstance(column, pa.Array):
        return column
    if pa.types.is_fixed_size_list(type_):
        return pa.FixedSizeListArray.from_arrays(pa.array(np.ravel(column), type_.value_type), type_.list_size)
    return pa.array(column, type_)


class _Shards:
    """Which chunk-NNN/file-NNN a stream writes to: the next file once one passes its size."""

    def __init__(self, template: str, root: Path, limit_mb: int, **keys: str):
        self.template, self.root, self.limit, self.keys = template, root, limit_mb * 2**20, keys
        self.chunk = self.file = 0

    @property
    def path(self) -> Path:
        path = self.root / self.template.format(chunk_index=self.chunk, file_index=self.file, **self.keys)
        path.parent.mkdir(parents=True, exist_ok=True)
        return path

    def full(self) -> bool:
        path = self.path
        return path.exists() and path.stat().st_size >= self.limit

    def advance(self) -> None:
        self.chunk, self.file = (self.chunk + 1, 0) if self.file == CHUNKS_SIZE - 1 else (self.chunk, self.file + 1)


class _Video:
    """One camera's mp4 files: frames appended as episodes come, a new file past the size limit."""

    def __init__(self, root: Path, camera: str, spec: EnvSpec, fps: int):
        if spec.image_height % 2 or spec.image_width % 2:
            raise ValueError(f"video: {VIDEO_CODEC} in {PIX_FMT} needs even image sizes, got "
                             f"{spec.image_height}x{spec.image_width}; export without video")
        self.key, self.spec, self.fps = image_key(camera), spec, fps
        self.shards = _Shards(VIDEO_PATH, root, VIDEO_FILE_MB, video_key=self.key)
        self.container = self.stream = None
        self.frames_in_file = 0

    def add(self, frames: np.ndarray) -> dict:
        """Append one episode's frames; its videos/<key>/... columns."""
        if self.container is not None and self.shards.full():
            self._close()
            self.shards.advance()
        if self.container is None:
            self.container = av.open(str(self.shards.path), "w")
            self.stream = self.container.add_stream(VIDEO_ENCODER, rate=self.fps, options=VIDEO_OPTIONS)
            self.stream.height, self.stream.width, self.stream.pix_fmt = (self.spec.image_height,
                                                                          self.spec.image_width, PIX_FMT)
            self.frames_in_file = 0
        for frame in frames:
            self.container.mux(self.stream.encode(av.VideoFrame.from_ndarray(frame, format="rgb24")))
        start = self.frames_in_file
        self.frames_in_file += len(frames)
        return {f"videos/{self.key}/chunk_index": self.shards.chunk, f"videos/{self.key}/file_index": self.shards.file,
                f"videos/{self.key}/from_timestamp": start / self.fps,
                f"videos/{self.key}/to_timestamp": self.frames_in_file / self.fps}

    def _close(self) -> None:
        self.container.mux(self.stream.encode())
        self.container.close()
        self.container = None

    def close(self) -> None:
        if self.container is not None:
            self._close()


# The columns each episode row carries besides LeRobot's own: what the store knows.
EPISODE_EXTRAS = pa.schema([
    ("store_episode_id", pa.int64()), ("protocol", pa.string()), ("split", pa.string()),
    ("label_source", pa.string()), ("label", pa.bool_()), ("simulator_success", pa.bool_()),
    ("votes", pa.list_(pa.bool_())), ("key_events", pa.list_(pa.struct([("step", pa.int64()), ("kind", pa.string())]))),
    ("seed", pa.int64()), ("sim_config", pa.string()),
])


class LeRobotWriter:
    """Writes a LeRobot v3.0 dataset under `root`, one `add(episode)` at a time; `close()`
    writes the metadata. Episodes of one split must come together (info.json's splits are ranges)."""

    def __init__(self, root: Path, spec: EnvSpec, fps: int, video: bool = False):
        self.root, self.spec, self.fps, self.video = Path(root), spec, fps, video
        self.features = features(spec, fps, video)
        self.schema = data_schema(self.features)
        self.data = _Shards(DATA_PATH, self.root, DATA_FILE_MB)
        self._parquet: pq.ParquetWriter | None = None
        self.videos = {camera: _Video(self.root, camera, spec, fps) for camera in CAMERAS} if video else {}
        self.tasks: dict[str, int] = {}
        self.episodes: list[dict] = []
        self.splits: dict[str, list[int]] = {}
        self.frames = 0

    def add(self, episode: StoredEpisode) -> None:
        index = len(self.episodes)
        steps = episode.num_steps
        task_index = self.tasks.setdefault(episode.task, len(self.tasks))
        frame_index = np.arange(steps)
        state = np.concatenate([np.asarray(getattr(episode, key), np.float32).reshape(steps + 1, -1)
                                for key in state_keys(self.spec)], axis=1)[:steps]
        success = np.zeros(steps, bool)
        success[-1] = episode.label
        columns = {ACTION: episode.actions, STATE: state, REWARD: episode.rewards, DONE: episode.dones.astype(bool),
                   SUCCESS: success, KEY_EVENT: episode.events_at(),
                   "timestamp": (frame_index / self.fps).astype(np.float32), "frame_index": frame_index,
                   "episode_index": np.full(steps, index), "index": self.frames + frame_index,
                   "task_index": np.full(steps, task_index)}
        row = {"episode_index": index, "tasks": [episode.task], "length": steps}
        stats = {key: lerobot_stats.feature_stats(value) for key, value in columns.items() if key != KEY_EVENT}
        sample = lerobot_stats.image_sample(steps)
        for camera in CAMERAS:
            key = image_key(camera)
            if self.video:
                pixels = episode.decoded(camera, np.arange(steps))
                row.update(self.videos[camera].add(pixels))
                stats[key] = lerobot_stats.image_stats(pixels[sample])
            else:
                pngs = episode.frames[camera][:steps]
                columns[key] = pa.StructArray.from_arrays([pa.array(pngs, pa.binary()), pa.nulls(steps, pa.string())],
                                                          fields=list(IMAGE_STRUCT))
                stats[key] = lerobot_stats.image_stats(episode.decoded(camera, sample))
        row.update(self._write_data(columns))
        row.update({"dataset_from_index": self.frames, "dataset_to_index": self.frames + steps,
                    "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0})
        row.update({f"stats/{key}/{name}": value.tolist() for key, s in stats.items() for name, value in s.items()})
        row.update(store_episode_id=episode.episode_id, protocol=episode.protocol, split=episode.split,
                   label_source=episode.label_source, label=episode.label,
                   simulator_success=episode.simulator_success, votes=list(episode.votes),
                   key_events=[{"step": step, "kind": kind} for step, kind in episode.key_events],
                   seed=episode.seed, sim_config=json.dumps(episode.sim_config, sort_keys=True))
        self.episodes.append({"row": row, "stats": stats})
        self.splits.setdefault(episode.split, []).append(index)
        self.frames += steps

    def _write_data(self, columns: dict) -> dict:
        if self._parquet is not None and self.data.full():
            self._parquet.close()
            self._parquet = None
            self.data.advance()
        if self._parquet is None:
            self._parquet = pq.ParquetWriter(self.data.path, self.schema, compression="snappy")
        self._parquet.write_table(pa.Table.from_arrays([_arrow(columns[f.name], f.type) for f in self.schema],
                                                       schema=self.schema))
        return {"data/chunk_index": self.data.chunk, "data/file_index": self.data.file}

    def close(self) -> None:
        if not self.episodes:
            raise ValueError("episodes: a LeRobot dataset needs at least one")
        if self._parquet is not None:
            self._parquet.close()
        for video in self.videos.values():
            video.close()
        self._write_episodes()
        self._write_tasks()
        stats = {key: lerobot_stats.aggregate([e["stats"][key] for e in self.episodes])
                 for key in self.episodes[0]["stats"]}
        (self.root / "meta" / "stats.json").write_text(json.dumps(lerobot_stats.as_json(stats), indent=2))
        (self.root / "meta" / "info.json").write_text(json.dumps(self.info(), indent=2))

    def info(self) -> dict:
        return {"codebase_version": CODEBASE_VERSION, "robot_type": ROBOT_TYPE,
                "total_episodes": len(self.episodes), "total_frames": self.frames, "total_tasks": len(self.tasks),
                "chunks_size": CHUNKS_SIZE, "data_files_size_in_mb": DATA_FILE_MB,
                "video_files_size_in_mb": VIDEO_FILE_MB, "fps": self.fps, "splits": self._split_ranges(),
                "data_path": DATA_PATH, "video_path": VIDEO_PATH if self.video else None,
                "features": self.features}

    def _split_ranges(self) -> dict[str, str]:
        ranges = {}
        for split, indices in self.splits.items():
            if indices != list(range(indices[0], indices[-1] + 1)):
                raise ValueError(f"split: the {split} episodes must come together, got indices {indices[:10]}")
            ranges[split] = f"{indices[0]}:{indices[-1] + 1}"
        return ranges

    def _write_episodes(self) -> None:
        rows = [e["row"] for e in self.episodes]
        extras = {field.name: pa.array([r.pop(field.name) for r in rows], field.type) for field in EPISODE_EXTRAS}
        table = pa.Table.from_pylist(rows)
        for name, array in extras.items():
            table = table.append_column(name, array)
        path = self.root / EPISODES_PATH
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(table, path)

    def _write_tasks(self) -> None:
        """tasks.parquet as pandas writes a frame indexed by task (LeRobot reads it with pandas
        and takes a task's string from the index)."""
        tasks = list(self.tasks)
        pandas = {"index_columns": ["task"], "column_indexes": [],
                  "columns": [{"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
                               "numpy_type": "int64", "metadata": None},
                              {"name": "task", "field_name": "task", "pandas_type": "unicode",
                               "numpy_type": "object", "metadata": None}],
                  "creator": {"library": "pyarrow", "version": pa.__version__}, "pandas_version": "2.2.0"}
        table = pa.table({"task_index": pa.array([self.tasks[t] for t in tasks], pa.int64()),
                          "task": pa.array(tasks, pa.string())}).replace_schema_metadata({"pandas": json.dumps(pandas)})
        pq.write_table(table, self.root / "meta" / "tasks.parquet")


def whole_fps(control_dt: float) -> int:
    """LeRobot's fps is a whole number of frames per second: the control rate, if it is one."""
    fps = 1.0 / control_dt
    if not math.isclose(fps, round(fps), rel_tol=1e-6):
        raise ValueError(f"fps: LeRobot needs whole frames per second; a {control_dt} s control period "
                         f"is {fps:.4g} per second")
    return round(fps)

