"""A trained policy as an action source for the episode runner, stacking observations exactly
as training does: the last FRAME_STACK observations, oldest first, o_0 repeated until there
are enough.

    runner.run("evaluation", seed, PolicyActor(load_model("runs/iql-0")))

One actor plays one episode (it keeps that episode's frame history).
"""

from __future__ import annotations

from collections import deque

import jax
import numpy as np

from vbt_core.contract import Action
from vbt_core.data import FRAME_STACK
from vbt_core.learn.keys import new_key
from vbt_core.learn.model import Model


def stack(history: deque) -> dict[str, np.ndarray]:
    """A batch of one stacked observation from the last FRAME_STACK env observations."""
    return {key: np.stack([np.asarray(o[key], np.float32 if key == "gripper_closed" else None)
                           for o in history])[None] for key in history[0]}


class PolicyActor:
    def __init__(self, model: Model, *, sample: bool = False, seed: int = 0):
        """sample: draw actions from pi (seeded); else take its mode."""
        self.model, self.sample = model, sample
        self.key = new_key(seed)
        self.history: deque = deque(maxlen=FRAME_STACK)

    def __call__(self, observation: dict) -> Action:
        if not self.history:
            self.history.extend([observation] * FRAME_STACK)
        else:
            self.history.append(observation)
        key = None
        if self.sample:
            self.key, key = jax.random.split(self.key)
        dx, dy, dz, gripper, terminate = self.model.act(stack(self.history), key)[0].tolist()
        return Action(dx, dy, dz, int(round(gripper)), int(round(terminate)))
