"""The contract every part relies on, declared once (ARCHITECTURE.md's fixed points).

The simulator follows it (`ShirtGraspEnv.spec`); the recorder validates every step against
it, datasets pay rewards by it, learning scales actions by it and saves it in checkpoints,
and export names its features from it. numpy only: the store and the CLI import it without
loading MuJoCo.

    spec = EnvSpec(image_height=96, image_width=96, max_steps=100)
    spec.action_spec()["dx"]      # ArraySpec(shape=(), dtype='float32', minimum=-0.05, ...)
    spec.check_action(action)     # ValueError naming the field, or the Action
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

ACTION_FIELDS = ("dx", "dy", "dz", "gripper", "terminate")
MAX_DELTA = 0.05  # metres per step; the env clips dx, dy, dz to +-MAX_DELTA
MAX_STEPS = 100  # the step that reaches it ends the episode as truncated
CAMERAS = ("wrist", "overhead")
OBSERVATION_KEYS = (*CAMERAS, "ee_pos", "gripper_closed")
STEP_REWARD = -0.01  # on every transition but a success's final one
SUCCESS_REWARD = 1.0  # on the final transition of a successful episode (the paper's +1)


@dataclass(frozen=True)
class Action:
    """dx, dy, dz in metres (clipped by the env to +-MAX_DELTA); gripper 0 open / 1 closed;
    terminate 0 / 1 ends the episode now."""

    dx: float = 0.0
    dy: float = 0.0
    dz: float = 0.0
    gripper: int = 0
    terminate: int = 0

    def to_array(self) -> np.ndarray:
        return np.array([self.dx, self.dy, self.dz, self.gripper, self.terminate], dtype=np.float32)

    def to_dict(self) -> dict[str, float]:
        return {name: getattr(self, name) for name in ACTION_FIELDS}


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
        missing = [f for f in ACTION_FIELDS if f not in action]
        extra = [k for k in action if k not in ACTION_FIELDS]
        if missing or extra:
            raise ValueError(f"action: expected keys {list(ACTION_FIELDS)}, missing {missing}, unknown {extra}")
        values = dict(action)
    else:
        array = np.asarray(action)
        if array.shape != (len(ACTION_FIELDS),):
            raise ValueError(f"action: expected shape (5,) as {list(ACTION_FIELDS)}, got shape {array.shape}")
        values = dict(zip(ACTION_FIELDS, array.tolist()))
    return Action(
        dx=_metres("dx", values["dx"]),
        dy=_metres("dy", values["dy"]),
        dz=_metres("dz", values["dz"]),
        gripper=_flag("gripper", values["gripper"]),
        terminate=_flag("terminate", values["terminate"]),
    )


def clip_action(action: Action) -> Action:
    """The action with each displacement clipped to +-MAX_DELTA: what the env executes."""
    dx, dy, dz = (float(np.clip(v, -MAX_DELTA, MAX_DELTA)) for v in (action.dx, action.dy, action.dz))
    return Action(dx, dy, dz, action.gripper, action.terminate)


def reward(ended: bool, succeeded: bool) -> float:
    """SUCCESS_REWARD on the final transition of a success, STEP_REWARD on every other."""
    return SUCCESS_REWARD if ended and succeeded else STEP_REWARD


def episode_rewards(num_steps: int, success: bool) -> np.ndarray:
    """The rewards of a whole episode from its episode-level label (simulator, operator claim
    or labeler majority: the caller chooses), as `reward` pays them step by step."""
    rewards = np.full(num_steps, STEP_REWARD, dtype=np.float32)
    if success:
        rewards[-1] = SUCCESS_REWARD
    return rewards


@dataclass(frozen=True)
class ArraySpec:
    """One action field or observation key: shape, dtype and bounds (dm_control's specs)."""

    shape: tuple[int, ...]
    dtype: str
    minimum: float
    maximum: float
    doc: str


@dataclass(frozen=True)
class EnvSpec:
    """The contract of one simulator configuration: what varies with it is the camera size
    and the step limit; the action's bounds (MAX_DELTA) and the reward are fixed."""

    image_height: int
    image_width: int
    max_steps: int = MAX_STEPS

    @classmethod
    def of(cls, sim_config: Mapping[str, Any]) -> "EnvSpec":
        """The spec of a stored simulator config (SimConfig.to_dict())."""
        missing = [k for k in ("image_height", "image_width") if k not in sim_config]
        if missing:
            raise ValueError(f"sim_config: missing {missing}")
        return cls(int(sim_config["image_height"]), int(sim_config["image_width"]),
                   int(sim_config.get("max_steps", MAX_STEPS)))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "EnvSpec":
        return cls(**data)

    def to_dict(self) -> dict:
        return asdict(self)

    def action_spec(self) -> dict[str, ArraySpec]:
        move = "metres the tool centre point moves along {} (the env clips to +-MAX_DELTA)"
        return {
            "dx": ArraySpec((), "float32", -MAX_DELTA, MAX_DELTA, move.format("x")),
            "dy": ArraySpec((), "float32", -MAX_DELTA, MAX_DELTA, move.format("y")),
            "dz": ArraySpec((), "float32", -MAX_DELTA, MAX_DELTA, move.format("z")),
            "gripper": ArraySpec((), "int64", 0, 1, "commanded gripper state: 0 open, 1 closed"),
            "terminate": ArraySpec((), "int64", 0, 1, "1 ends the episode at this step"),
        }

    def observation_spec(self) -> dict[str, ArraySpec]:
        image = (self.image_height, self.image_width, 3)
        return {
            "wrist": ArraySpec(image, "uint8", 0, 255, "RGB image of the wrist camera"),
            "overhead": ArraySpec(image, "uint8", 0, 255, "RGB image of the overhead camera"),
            "ee_pos": ArraySpec((3,), "float32", -math.inf, math.inf, "tool centre point, metres"),
            "gripper_closed": ArraySpec((), "int64", 0, 1, "gripper state after the step: 0 or 1"),
        }

    def check_action(self, action: Action | Mapping[str, Any]) -> Action:
        """The executed action: well formed and within bounds, or ValueError naming the field."""
        parsed = parse_action(action)
        for name in ("dx", "dy", "dz"):
            value = getattr(parsed, name)
            if abs(value) > MAX_DELTA + 1e-9:
                raise ValueError(f"action.{name}: expected metres within +-{MAX_DELTA} (the env "
                                 f"clips to this; store what it executed), got {value!r}")
        return parsed

    def check_observation(self, obs: Mapping[str, Any]) -> None:
        """ValueError naming the key that is missing or has the wrong shape or type."""
        missing = [k for k in OBSERVATION_KEYS if k not in obs]
        if missing:
            raise ValueError(f"obs: missing keys {missing}; expected {list(OBSERVATION_KEYS)}")
        for key, spec in self.observation_spec().items():
            value = np.asarray(obs[key])
            if spec.dtype == "uint8":
                if value.shape != spec.shape or value.dtype != np.uint8:
                    raise ValueError(f"obs.{key}: expected uint8 {spec.shape}, got {value.dtype} {value.shape}")
            elif key == "ee_pos":
                if value.size != 3 or not np.isfinite(value.astype(np.float64)).all():
                    raise ValueError(f"obs.ee_pos: expected 3 finite values, got shape {value.shape}")
            elif value.shape != () or value.item() not in (0, 1):
                raise ValueError(f"obs.{key}: expected 0 or 1, got {obs[key]!r}")
