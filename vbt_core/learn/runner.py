"""Run a trained policy in ShirtGraspEnv, stacking observations exactly as training does:
the last FRAME_STACK observations, oldest first, o_0 repeated until there are enough.

    rollout = PolicyRunner(load_model("runs/iql-0"), ShirtGraspEnv(SimConfig())).run(seed=3)
    rollout.success, rollout.actions
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import jax
import numpy as np

from vbt_core.data import ACTION_FIELDS, FRAME_STACK
from vbt_core.learn.keys import new_key
from vbt_core.learn.model import Model



@dataclass
class Rollout:
    """One episode: o_0..o_T (single frames as the env gave them), a_0..a_{T-1}, r, infos."""

    seed: int
    observations: list[dict] = field(default_factory=list)
    actions: list[np.ndarray] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    infos: list[dict] = field(default_factory=list)
    terminated: bool = False
    truncated: bool = False

    @property
    def success(self) -> bool:
        return bool(self.infos and self.infos[-1].get("success", False))

    @property
    def num_steps(self) -> int:
        return len(self.actions)


def stack(history: deque) -> dict[str, np.ndarray]:
    """A batch of one stacked observation from the last FRAME_STACK env observations."""
    return {key: np.stack([np.asarray(o[key], np.float32 if key == "gripper_closed" else None)
                           for o in history])[None] for key in history[0]}


class PolicyRunner:
    def __init__(self, model: Model, env, *, sample: bool = False, seed: int = 0):
        """sample: draw actions from pi (seeded); else take its mode."""
        self.model, self.env, self.sample = model, env, sample
        self.key = new_key(seed)

    def run(self, seed: int, max_steps: int | None = None) -> Rollout:
        """One episode from `env.reset(seed)` until it terminates, truncates or `max_steps`."""
        obs = self.env.reset(seed=seed)
        rollout = Rollout(seed=seed, observations=[obs])
        history = deque([obs] * FRAME_STACK, maxlen=FRAME_STACK)
        while max_steps is None or rollout.num_steps < max_steps:
            key = None
            if self.sample:
                self.key, key = jax.random.split(self.key)
            action = self.model.act(stack(history), key)[0]
            command = dict(zip(ACTION_FIELDS, action.tolist()))
            command["gripper"], command["terminate"] = int(round(command["gripper"])), int(round(command["terminate"]))
            obs, reward, terminated, truncated, info = self.env.step(command)
            history.append(obs)
            rollout.observations.append(obs)
            rollout.actions.append(action)
            rollout.rewards.append(float(reward))
            rollout.infos.append(info)
            if terminated or truncated:
                rollout.terminated, rollout.truncated = bool(terminated), bool(truncated)
                break
        return rollout
