"""A trained policy as an action source for the episode runner, stacking observations exactly
as training does: the last FRAME_STACK observations, oldest first, o_0 repeated until there
are enough.

    runner.run("evaluation", seed, PolicyActor(load_model("runs/iql-0")))

One actor plays one episode (it keeps that episode's frame history). An A/B evaluation steps
many episodes together, one `act_batch` call for all of them.
"""

from __future__ import annotations

from collections import deque

import jax
import numpy as np

from vbt_core.contract import Action
from vbt_core.data import FRAME_STACK
from vbt_core.learn.keys import new_key
from vbt_core.learn.model import Model


POLICY_BATCH = 8
"""The most rows of one act_batch call (each new row count compiles the policy once more)."""


def stack(history: deque) -> dict[str, np.ndarray]:
    """A batch of one stacked observation from the last FRAME_STACK env observations."""
    return {key: np.stack([np.asarray(o[key], np.float32 if key == "gripper_closed" else None)
                           for o in history])[None] for key in history[0]}


class FrameStack:
    """One episode's last FRAME_STACK observations, oldest first, o_0 repeated until there are
    enough, as training stacks them."""

    def __init__(self):
        self.history: deque = deque(maxlen=FRAME_STACK)

    def push(self, observation: dict) -> dict[str, np.ndarray]:
        """Add the observation just seen; the stack (a batch of one) the policy acts on."""
        if not self.history:
            self.history.extend([observation] * FRAME_STACK)
        else:
            self.history.append(observation)
        return stack(self.history)


def to_action(row: np.ndarray) -> Action:
    dx, dy, dz, gripper, terminate = row.tolist()
    return Action(dx, dy, dz, int(round(gripper)), int(round(terminate)))


def act_batch(model: Model, stacks: list[dict[str, np.ndarray]], rows: int = POLICY_BATCH) -> list[Action]:
    """The mode of pi for each stack (FrameStack.push), each row computed on its own
    (Model.act_rows): the same actions one stack at a time would get. Calls of `rows` rows
    (at most POLICY_BATCH), padded: one compiled shape for a caller that keeps `rows`."""
    rows = min(rows, POLICY_BATCH)
    actions = []
    for start in range(0, len(stacks), rows):
        chunk = stacks[start:start + rows]
        padded = chunk + chunk[:1] * (rows - len(chunk))
        batch = {key: np.concatenate([s[key] for s in padded]) for key in chunk[0]}
        actions += [to_action(row) for row in model.act_rows(batch, len(chunk))[:len(chunk)]]
    return actions


class PolicyActor:
    def __init__(self, model: Model, *, sample: bool = False, seed: int = 0):
        """sample: draw actions from pi (seeded); else take its mode."""
        self.model, self.sample = model, sample
        self.key = new_key(seed)
        self.frames = FrameStack()

    def __call__(self, observation: dict) -> Action:
        key = None
        if self.sample:
            self.key, key = jax.random.split(self.key)
        return to_action(self.model.act(self.frames.push(observation), key)[0])
