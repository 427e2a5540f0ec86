"""Synthetic episodes for store tests (imported by tests/app/db and tests/app/cli).

Synthetic frames are flat images whose value encodes (episode seed, observation index), so
tests can tell exactly which frame came back."""

from __future__ import annotations

import numpy as np

from app.db.recorder import EpisodeRecorder
from vbt_core.protocols.runner import StepRecord

SIZE = 16
SIM_CONFIG = {"image_height": SIZE, "image_width": SIZE}


def synthetic_obs(seed: int, index: int) -> dict:
    value = (seed * 7 + index) % 256
    return {"wrist": np.full((SIZE, SIZE, 3), value, np.uint8),
            "overhead": np.full((SIZE, SIZE, 3), 255 - value, np.uint8),
            "ee_pos": np.array([0.4, 0.0, 0.01 * index], np.float32),
            "gripper_closed": index % 2}


def synthetic_step(index: int, action, obs: dict, reward: float = -0.01, terminated: bool = False,
                   truncated: bool = False, info: dict | None = None, phase: str = "failure",
                   key_events=(), physics: np.ndarray | None = None) -> StepRecord:
    """A step record as the episode runner hands it to the recorder."""
    return StepRecord(index, action, obs, reward, terminated, truncated, info or {}, phase, tuple(key_events),
                      np.zeros(3) if physics is None else physics)


def record_synthetic(sessions, protocol: str = "vbt", num_steps: int = 5, seed: int = 0,
                     success: bool = True, operator_success: bool | None = None,
                     terminate: bool = True, operator: str = "scripted") -> int:
    rec = EpisodeRecorder(sessions, operator)
    episode_id = rec.start(protocol, seed, SIM_CONFIG, synthetic_obs(seed, 0))
    for i in range(num_steps):
        last = i == num_steps - 1
        action = {"dx": 0.01, "dy": -0.01, "dz": 0.0, "gripper": i % 2,
                  "terminate": int(last and terminate)}
        rec.record(synthetic_step(i, action, synthetic_obs(seed, i + 1), -0.01 + (1.0 if last and success else 0.0),
                                  last and terminate, last and not terminate,
                                  {"lift_fraction": 0.0, "success": bool(last and success)},
                                  physics=np.arange(8, dtype=np.float64) + i))
    rec.finish("complete", success=success, lift_fraction=0.9 if success else 0.0,
               operator_success=operator_success, conforms=True)
    return episode_id
