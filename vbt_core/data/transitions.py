"""Transitions (o_t, a_t, r_t, o_{t+1}, mask) over stored episodes, stacked by index.

Every observation is held once, in arrays concatenated over episodes. A stacked observation
is an index row of FRAME_STACK positions into them (oldest first); at an episode's start the
row repeats o_0, so o_t for t < 3 is [o_0, .., o_0, .., o_t]. Batches gather through these
index rows, so the four copies exist only in the batch handed to the learner.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from vbt_core.contract import OBSERVATION_KEYS, EnvSpec, episode_rewards
from vbt_core.data.episode import EpisodeArrays

FRAME_STACK = 4

Batch = dict[str, object]
"""{"observations": {key: array}, "actions": (B, 5), "rewards": (B,), "masks": (B,),
"next_observations": {key: array}}; observation arrays are (B, FRAME_STACK, ...)."""


def rewards_and_masks(terminated: np.ndarray, success: bool) -> tuple[np.ndarray, np.ndarray]:
    """One episode's rewards (from its episode-level label, by `episode_rewards`) and bootstrap
    masks: what training learns from, and what export writes (done = 1 - mask).

    The final transition is terminal however the episode ended, by terminate or at the step
    limit: the episode is over and its label has been paid there (the paper's timeout). A
    truncated success that bootstrapped would be worth 1 + gamma V, twice any real return."""
    masks = 1.0 - np.asarray(terminated).astype(np.float32)
    masks[-1] = 0.0
    return episode_rewards(len(terminated), success), masks


def returns_to_go(rewards: np.ndarray, masks: np.ndarray, gamma: float) -> np.ndarray:
    """G_t = r_t + gamma * mask_t * G_{t+1} over one episode's transitions: the discounted
    return that Q(s_t, a_t) should predict, realised in the data (a mask of 0 ends it)."""
    returns = np.zeros(len(rewards), np.float64)
    following = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        following = returns[t] = rewards[t] + gamma * masks[t] * following
    return returns


def stack_indices(num_steps: int, offset: int = 0, stack: int = FRAME_STACK) -> np.ndarray:
    """(num_steps + 1, stack) rows of observation positions, oldest first, for o_0..o_T of one
    episode whose o_0 sits at `offset`; positions before o_0 repeat o_0."""
    t = np.arange(num_steps + 1)[:, None] + np.arange(1 - stack, 1)[None, :]
    return offset + np.maximum(t, 0)


class TransitionDataset:
    """All transitions of some episodes, with rewards from one episode-level label each.

    `success` maps episode id -> label (simulator ground truth, operator claim or labeler
    majority: the source is the caller's choice); rewards follow `episode_rewards`.
    `masks` is 0 on each episode's final transition, 1 elsewhere (`rewards_and_masks` says
    why). `spec` is the
    contract the episodes were recorded under; training saves it with its checkpoints.
    """

    def __init__(self, episodes: Sequence[EpisodeArrays], success: Mapping[int, bool],
                 spec: EnvSpec | None = None):
        self.spec = spec
        if not episodes:
            raise ValueError("episodes: need at least one episode")
        missing = [e.episode_id for e in episodes if e.episode_id not in success]
        if missing:
            raise ValueError(f"success: no label for episodes {missing[:10]}")
        self._obs = {key: np.concatenate([getattr(e, key) for e in episodes]) for key in OBSERVATION_KEYS}
        self._obs["gripper_closed"] = self._obs["gripper_closed"].astype(np.float32, copy=False)
        self._obs["ee_pos"] = self._obs["ee_pos"].astype(np.float32, copy=False)
        obs_rows, next_rows, self._slices = [], [], {}
        offset = start = 0
        for e in episodes:
            rows = stack_indices(e.num_steps, offset)
            obs_rows.append(rows[:-1])
            next_rows.append(rows[1:])
            self._slices[e.episode_id] = slice(start, start + e.num_steps)
            offset += e.num_steps + 1
            start += e.num_steps
        self._obs_index = np.concatenate(obs_rows)
        self._next_index = np.concatenate(next_rows)
        self.actions = np.concatenate([e.actions for e in episodes]).astype(np.float32, copy=False)
        targets = [rewards_and_masks(e.terminated, bool(success[e.episode_id])) for e in episodes]
        self.rewards = np.concatenate([rewards for rewards, _ in targets])
        self.masks = np.concatenate([masks for _, masks in targets])

    def __len__(self) -> int:
        return len(self.actions)

    @property
    def episode_ids(self) -> list[int]:
        return list(self._slices)

    @property
    def num_observations(self) -> int:
        return len(self._obs["wrist"])

    @property
    def nbytes(self) -> int:
        """Memory held by the observation arrays (each frame once)."""
        return sum(array.nbytes for array in self._obs.values())

    def map_frames(self, fn: Callable[[np.ndarray], np.ndarray]) -> "TransitionDataset":
        """The same transitions with each camera's frames (N, H, W, 3) replaced by fn(frames):
        the learner downsamples them once this way rather than in every batch."""
        out = copy.copy(self)
        out._obs = {key: fn(x) if x.dtype == np.uint8 else x for key, x in self._obs.items()}
        return out

    def batch(self, indices: np.ndarray) -> Batch:
        """The transitions at `indices` (positions in 0..len-1), in that order."""
        indices = np.asarray(indices)
        return {
            "observations": self._gather(self._obs_index[indices]),
            "actions": self.actions[indices],
            "rewards": self.rewards[indices],
            "masks": self.masks[indices],
            "next_observations": self._gather(self._next_index[indices]),
        }

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        """`batch_size` transitions drawn uniformly with replacement."""
        if batch_size < 1:
            raise ValueError(f"batch_size: expected >= 1, got {batch_size}")
        return self.batch(rng.integers(0, len(self), size=batch_size))

    def episode(self, episode_id: int) -> Batch:
        """All transitions of one episode, t = 0..T-1 in order (for Q/V curves)."""
        if episode_id not in self._slices:
            raise KeyError(f"episode_id: {episode_id} is not in this dataset")
        return self.batch(np.arange(len(self))[self._slices[episode_id]])

    def _gather(self, rows: np.ndarray) -> dict[str, np.ndarray]:
        return {key: array[rows] for key, array in self._obs.items()}
