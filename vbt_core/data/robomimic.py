"""robomimic's HDF5 layout (robomimic/utils/dataset.py reads it), written one demo at a time.

    data                attrs total (steps), env_args (JSON: env_name, type, env_kwargs = the
                        simulator config), action_fields / action_low / action_high (the scale)
    data/demo_<i>       attrs num_samples, and what the store knows: episode id, protocol, split,
                        label source and label, votes, key events (JSON), seed, sim_config
        actions         (T, 5) float32, each field mapped linearly from its contract bounds to [-1, 1]
        rewards, dones  (T,) as training computes them (dones: 1 on the final transition)
        states          (T, S) float64, the stored physics state after each action (so it goes
                        with next_obs t; the state before the first action is the seed's reset)
        obs/<key>       observation t, next_obs/<key> observation t + 1: images uint8 (T, H, W, 3),
                        low-dimensional keys float32 (T, D) (robomimic wants a feature axis)
        frames/<camera> the camera's T + 1 frames, stored once: obs/<camera> and next_obs/<camera>
                        are virtual datasets over its rows 0..T-1 and 1..T, which h5py reads as
                        ordinary arrays (half the file a second copy would take)
    mask/train, mask/valid   demo names of the dataset's train and held-out splits

States are written as the store keeps them: each is one zlib stream, which is what HDF5's
gzip filter holds per chunk, so a chunk of one row is copied in without recompressing.

The file is written once and read once (streamed, or opened by another tool), so after each
demo the kernel is told it need not keep the pages written so far in its cache
(POSIX_FADV_DONTNEED: it writes them back, then drops them). The cache then stays the size
of a demo or two rather than the file's (605 MB for 10,000 steps, pushing the store's own
pages out), and the kernel reuses the pages it has just dropped. Here (a VM whose fresh pages
are slow to touch) a 10,000-step export's system time fell from 1.6-2.1 s to 1.05-1.13 s.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import h5py
import numpy as np

from vbt_core.contract import EnvSpec
from vbt_core.data.codec import decode_physics
from vbt_core.data.stored_episode import StoredEpisode

ENV_NAME = "ShirtGrasp"
# robomimic's EnvType.GYM_TYPE: not robosuite. Nothing registers this env with gym, so
# robomimic cannot roll out in it; offline training reads only the data.
ENV_TYPE = 2
MASKS = {"train": "train", "heldout": "valid"}  # our split -> robomimic's filter key
_MAKE_PARENTS = h5py.h5p.create(h5py.h5p.LINK_CREATE)  # obs/ and next_obs/ made as needed
_MAKE_PARENTS.set_create_intermediate_group(True)


def action_scale(spec: EnvSpec) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Field names and the bounds mapped to -1 and 1, from the contract's action spec."""
    fields = spec.action_spec()
    return (list(fields), np.array([f.minimum for f in fields.values()], np.float64),
            np.array([f.maximum for f in fields.values()], np.float64))


def scale_actions(actions: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    return (2.0 * (actions - low) / (high - low) - 1.0).astype(np.float32)


class RobomimicWriter:
    """Writes `path` one `add(episode)` at a time; `close()` adds the totals and the masks."""

    def __init__(self, path: Path, spec: EnvSpec, sim_config: dict):
        self.spec = spec
        self.fields, self.low, self.high = action_scale(spec)
        self.file = h5py.File(path, "w")
        self.data = self.file.create_group("data")
        self.data.attrs["env_args"] = json.dumps({"env_name": ENV_NAME, "type": ENV_TYPE, "env_kwargs": sim_config})
        self.data.attrs["action_fields"] = self.fields
        self.data.attrs["action_low"] = self.low
        self.data.attrs["action_high"] = self.high
        self.total = 0
        self.masks: dict[str, list[str]] = {mask: [] for mask in MASKS.values()}

    def add(self, episode: StoredEpisode) -> None:
        name = f"demo_{sum(len(m) for m in self.masks.values())}"
        demo = self.data.create_group(name)
        steps = episode.num_steps
        demo.attrs.update({
            "num_samples": steps, "store_episode_id": episode.episode_id, "protocol": episode.protocol,
            "task": episode.task, "split": episode.split, "label_source": episode.label_source,
            "label": episode.label, "votes": json.dumps(list(episode.votes)),
            "simulator_success": json.dumps(episode.simulator_success),
            "key_events": json.dumps([{"step": s, "kind": k} for s, k in episode.key_events]),
            "seed": episode.seed, "sim_config": json.dumps(episode.sim_config, sort_keys=True)})
        demo.create_dataset("actions", data=scale_actions(episode.actions, self.low, self.high))
        demo.create_dataset("rewards", data=episode.rewards)
        demo.create_dataset("dones", data=episode.dones)
        self._states(demo, episode.physics)
        for key, spec in self.spec.observation_spec().items():
            if spec.dtype == "uint8":
                self._frames(demo, key, episode.decoded(key))
            else:
                values = np.asarray(getattr(episode, key), np.float32).reshape(steps + 1, -1)
                demo.create_dataset(f"obs/{key}", data=values[:-1])
                demo.create_dataset(f"next_obs/{key}", data=values[1:])
        self.masks[MASKS[episode.split]].append(name)
        self.total += steps
        self._uncache()

    @staticmethod
    def _frames(demo: h5py.Group, key: str, frames: np.ndarray) -> None:
        """A camera's T + 1 frames stored once; obs and next_obs are views of rows 0..T-1 and 1..T.

        The views are made with h5py's low-level calls (0.1 ms a view): through its
        VirtualLayout and VirtualSource each took 0.45 ms, and the two views of a camera's
        episode more than writing its 31 frames (0.5 ms)."""
        stored = demo.create_dataset(f"frames/{key}", data=frames)
        rows = (len(frames) - 1, *frames.shape[1:])
        view = h5py.h5s.create_simple(rows)
        for group, first in (("obs", 0), ("next_obs", 1)):
            source = h5py.h5s.create_simple(frames.shape)
            source.select_hyperslab((first,) + (0,) * (frames.ndim - 1), rows)
            layout = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
            layout.set_virtual(view, b".", stored.name.encode(), source)
            h5py.h5d.create(demo.id, f"{group}/{key}".encode(), h5py.h5t.py_create(frames.dtype), view,
                            dcpl=layout, lcpl=_MAKE_PARENTS).close()

    @staticmethod
    def _states(demo: h5py.Group, blobs: list[bytes]) -> None:
        width = len(decode_physics(blobs[0]))
        states = demo.create_dataset("states", shape=(len(blobs), width), dtype="<f8", chunks=(1, width),
                                     compression="gzip")
        for row, blob in enumerate(blobs):
            states.id.write_direct_chunk((row, 0), blob)

    def _uncache(self) -> None:
        """Let the kernel write back and drop the file's cached pages (the module docstring says why)."""
        if hasattr(os, "posix_fadvise"):  # not on macOS or Windows
            os.posix_fadvise(self.file.id.get_vfd_handle(), 0, 0, os.POSIX_FADV_DONTNEED)

    def close(self) -> None:
        self.data.attrs["total"] = self.total
        for mask, names in self.masks.items():
            self.file.create_dataset(f"mask/{mask}", data=np.array(names, dtype="S"))
        self.file.close()
