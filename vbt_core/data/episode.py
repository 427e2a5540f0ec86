"""An episode as arrays: T steps, T + 1 observations, each frame held once."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vbt_core.contract import ACTION_FIELDS


@dataclass(frozen=True)
class EpisodeArrays:
    """Observation arrays are indexed 0..T (obs t is what was seen before action t);
    step arrays 0..T-1. Frame stacking reads these by index, so nothing is copied."""

    episode_id: int
    wrist: np.ndarray  # uint8 (T+1, H, W, 3)
    overhead: np.ndarray  # uint8 (T+1, H, W, 3)
    ee_pos: np.ndarray  # float32 (T+1, 3)
    gripper_closed: np.ndarray  # float32 (T+1,)
    actions: np.ndarray  # float32 (T, 5): dx, dy, dz, gripper, terminate
    terminated: np.ndarray  # bool (T,)
    truncated: np.ndarray  # bool (T,)

    def __post_init__(self) -> None:
        steps = len(self.actions)
        if steps < 1:
            raise ValueError(f"episode {self.episode_id}: needs at least one step")
        for name in ("wrist", "overhead", "ee_pos", "gripper_closed"):
            if len(getattr(self, name)) != steps + 1:
                raise ValueError(f"episode {self.episode_id}: {name} has {len(getattr(self, name))} "
                                 f"observations, expected num_steps + 1 = {steps + 1}")
        for name in ("terminated", "truncated"):
            if len(getattr(self, name)) != steps:
                raise ValueError(f"episode {self.episode_id}: {name} has {len(getattr(self, name))} "
                                 f"entries, expected num_steps = {steps}")
        if self.actions.shape[1:] != (len(ACTION_FIELDS),):
            raise ValueError(f"episode {self.episode_id}: actions must be (T, 5), got {self.actions.shape}")
        if self.wrist.shape != self.overhead.shape:
            raise ValueError(f"episode {self.episode_id}: wrist {self.wrist.shape} and overhead "
                             f"{self.overhead.shape} differ in shape")

    @property
    def num_steps(self) -> int:
        return len(self.actions)
