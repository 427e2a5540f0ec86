"""The action contract: end-effector displacement, gripper state, terminate flag."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

FIELDS = ("dx", "dy", "dz", "gripper", "terminate")


@dataclass(frozen=True)
class Action:
    """dx, dy, dz in metres (clipped by the env to +-max_delta); gripper 0 open / 1 closed;
    terminate 0 / 1 ends the episode now."""

    dx: float = 0.0
    dy: float = 0.0
    dz: float = 0.0
    gripper: int = 0
    terminate: int = 0

    def to_array(self) -> np.ndarray:
        return np.array([self.dx, self.dy, self.dz, self.gripper, self.terminate], dtype=np.float32)

    def to_dict(self) -> dict[str, float]:
        return {name: getattr(self, name) for name in FIELDS}


def _flag(name: str, value: Any) -> int:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"action.{name}: expected 0 or 1, got {value!r}") from None
    if number not in (0.0, 1.0):
        raise ValueError(f"action.{name}: expected 0 or 1, got {value!r}")
    return int(number)


def _metres(name: str, value: Any) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"action.{name}: expected a finite number of metres, got {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"action.{name}: expected a finite number of metres, got {value!r}")
    return number


def parse_action(action: Action | Mapping[str, Any] | Sequence[float] | np.ndarray) -> Action:
    """Validate any accepted action form; raise ValueError naming the bad field."""
    if isinstance(action, Action):
        values = action.to_dict()
    elif isinstance(action, Mapping):
        missing = [f for f in FIELDS if f not in action]
        extra = [k for k in action if k not in FIELDS]
        if missing or extra:
            raise ValueError(f"action: expected keys {list(FIELDS)}, missing {missing}, unknown {extra}")
        values = dict(action)
    else:
        array = np.asarray(action)
        if array.shape != (5,):
            raise ValueError(f"action: expected shape (5,) as {list(FIELDS)}, got shape {array.shape}")
        values = dict(zip(FIELDS, array.tolist()))
    return Action(
        dx=_metres("dx", values["dx"]),
        dy=_metres("dy", values["dy"]),
        dz=_metres("dz", values["dz"]),
        gripper=_flag("gripper", values["gripper"]),
        terminate=_flag("terminate", values["terminate"]),
    )
