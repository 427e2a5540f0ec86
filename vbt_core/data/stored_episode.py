"""An episode as the store keeps it, with everything known about it: what export writes.

Frames stay PNG bytes and physics states stay zlib blobs (vbt_core.data.codec), so a format
that embeds PNGs copies them as they are and decoding happens only where pixels are needed.
Rewards and dones come from `rewards_and_masks`, the function training learns from.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from vbt_core.contract import CAMERAS
from vbt_core.data.codec import decode_pngs, start_decoding
from vbt_core.data.transitions import rewards_and_masks


@dataclass(frozen=True)
class StoredEpisode:
    """T steps and T + 1 observations (obs t is what was seen before action t)."""

    episode_id: int
    protocol: str
    task: str  # the protocol's instruction
    split: str  # "train" or "heldout"
    label: bool  # success under `label_source`: what the rewards pay
    label_source: str
    simulator_success: bool | None
    votes: tuple[bool, ...]  # the labelers' votes, in the order they were cast
    key_events: tuple[tuple[int, str], ...]  # (step, kind), by step
    seed: int
    sim_config: dict[str, Any]
    actions: np.ndarray  # float32 (T, 5), ACTION_FIELDS
    terminated: np.ndarray  # bool (T,)
    truncated: np.ndarray  # bool (T,)
    ee_pos: np.ndarray  # float32 (T+1, 3)
    gripper_closed: np.ndarray  # float32 (T+1,)
    frames: dict[str, list[bytes]]  # camera -> T + 1 PNGs
    physics: list[bytes] | None  # T zlib blobs, the state after each action; None if not read
    pixels: dict[str, np.ndarray] | None = None  # camera -> all T + 1 frames decoded (decoding)

    def __post_init__(self) -> None:
        steps = len(self.actions)
        lengths = {"ee_pos": len(self.ee_pos), "gripper_closed": len(self.gripper_closed),
                   **{camera: len(self.frames[camera]) for camera in CAMERAS}}
        wrong = {name: n for name, n in lengths.items() if n != steps + 1}
        if steps < 1 or wrong:
            raise ValueError(f"episode {self.episode_id}: {steps} steps need {steps + 1} observations, got {wrong}")

    @property
    def num_steps(self) -> int:
        return len(self.actions)

    @property
    def rewards(self) -> np.ndarray:
        return rewards_and_masks(self.terminated, self.label)[0]

    @property
    def dones(self) -> np.ndarray:
        """1 on the final transition (1 - training's bootstrap mask, rewards_and_masks)."""
        return (rewards_and_masks(self.terminated, self.label)[1] == 0).astype(np.uint8)

    def events_at(self) -> list[str]:
        """Per step, the kinds of the key events at it, comma-separated ('' for none)."""
        kinds = [[] for _ in range(self.num_steps)]
        for step, kind in self.key_events:
            kinds[step].append(kind)
        return [",".join(k) for k in kinds]

    def decoded(self, camera: str, indices: np.ndarray | None = None) -> np.ndarray:
        """uint8 (N, H, W, 3) pixels of `camera`'s frames at `indices` (default: all T + 1)."""
        if self.pixels is not None:
            return self.pixels[camera] if indices is None else self.pixels[camera][indices]
        pngs = self.frames[camera]
        return decode_pngs(pngs if indices is None else [pngs[i] for i in indices])

    def decoding(self) -> Callable[[], StoredEpisode]:
        """Start decoding every frame (codec.start_decoding); calling the result waits for them and
        gives this episode with its pixels. So decoding can run ahead of a writer."""
        pending = {camera: start_decoding(self.frames[camera]) for camera in CAMERAS}
        return lambda: replace(self, pixels={camera: wait() for camera, wait in pending.items()})
