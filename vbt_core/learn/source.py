"""What the trainer reads: any object that samples transition batches (numpy in, numpy out).

A batch is {"observations": obs, "actions": (B, 5), "rewards": (B,), "masks": (B,),
"next_observations": obs}. In obs, uint8 arrays are camera frames (B, T, H, W, 3), oldest first;
every other array is a float vector per sample (ee_pos (B, T, 3), gripper_closed (B, T), or
a `state` (B, D) in tests). Actions are dx, dy, dz in metres within +-0.05, then gripper and
terminate as 0/1. `masks` is 0 where the episode terminated at that transition.

`train` calls `sample` from one background thread (prefetch.py), never two at once. A source
may also offer `map_frames(fn)`, the same source with fn applied to each camera's frame array
(TransitionDataset does): `train` then downsamples the frames once, before the first batch,
instead of on device in every step.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from vbt_core.learn.preprocess import downsample_frames

Batch = dict[str, Any]


class DataSource(Protocol):
    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch: ...

    def __len__(self) -> int: ...


def at_image_size(source: DataSource, size: int, chunk: int = 2048) -> DataSource:
    """`source` with its frames downsampled to size x size where it can map them, as the
    networks' inputs are (preprocess.downsample_frames). A batch of 64 stacked transitions
    holds 512 frames of each camera, and every frame is sampled many times over a run."""
    map_frames = getattr(source, "map_frames", None)
    if map_frames is None:
        return source

    def downsample(frames: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(downsample_frames(frames[i:i + chunk], size))
                               for i in range(0, len(frames), chunk)])

    return map_frames(downsample)


def observation_spec(observations: dict[str, np.ndarray]) -> dict[str, list]:
    """Per key, [shape without the batch axis, dtype name]: enough to build the networks."""
    return {key: [list(np.shape(x)[1:]), np.asarray(x).dtype.name] for key, x in observations.items()}


def example_observations(spec: dict[str, list], batch_size: int = 1) -> dict[str, np.ndarray]:
    return {key: np.zeros((batch_size, *shape), dtype) for key, (shape, dtype) in spec.items()}


def check_batch(batch: Batch) -> None:
    """Fail early, naming the field, on batches that do not follow the contract above."""
    for key in ("observations", "actions", "rewards", "masks", "next_observations"):
        if key not in batch:
            raise ValueError(f"batch: missing {key!r}")
    size = len(batch["actions"])
    if np.shape(batch["actions"]) != (size, 5):
        raise ValueError(f"batch.actions: expected shape (B, 5), got {np.shape(batch['actions'])}")
    for key in ("rewards", "masks"):
        if np.shape(batch[key]) != (size,):
            raise ValueError(f"batch.{key}: expected shape ({size},), got {np.shape(batch[key])}")
    for part in ("observations", "next_observations"):
        for key, x in batch[part].items():
            x = np.asarray(x)
            if len(x) != size:
                raise ValueError(f"batch.{part}.{key}: batch axis {len(x)}, actions have {size}")
            if x.dtype == np.uint8 and (x.ndim != 5 or x.shape[-1] != 3):
                raise ValueError(f"batch.{part}.{key}: uint8 frames must be (B, T, H, W, 3), got {x.shape}")
