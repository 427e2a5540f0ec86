"""Tiny in-memory data sources with known answers, following learn.DataSource."""

from __future__ import annotations

import numpy as np

from vbt_core.learn import NetConfig
from vbt_core.sim import ShirtGraspEnv, SimConfig

TINY_MLP = NetConfig(image_size=16, channels=(4,), blocks=(0,), feature_dim=4, hidden_dims=(64, 64))
TINY_IMAGES = NetConfig(image_size=16, channels=(8, 8), blocks=(0, 1), feature_dim=16, hidden_dims=(32,),
                        stem="patch")  # as the small preset


def action(dx: float = 0.0, dy: float = 0.0, dz: float = 0.0, gripper: float = 0.0, terminate: float = 0.0):
    return np.array([dx, dy, dz, gripper, terminate], np.float32)


class TableSource:
    """Uniform draws, with replacement, from fixed arrays of transitions."""

    def __init__(self, observations, actions, rewards, masks, next_observations):
        self.observations, self.next_observations = observations, next_observations
        self.actions, self.rewards, self.masks = actions, rewards, masks

    def __len__(self) -> int:
        return len(self.actions)

    def batch(self, i: np.ndarray) -> dict:
        return {"observations": {k: v[i] for k, v in self.observations.items()},
                "next_observations": {k: v[i] for k, v in self.next_observations.items()},
                "actions": self.actions[i], "rewards": self.rewards[i], "masks": self.masks[i]}

    def sample(self, batch_size: int, rng: np.random.Generator) -> dict:
        return self.batch(rng.integers(0, len(self), batch_size))


class Chain:
    """States 0..n-1 seen as one-hot `state` vectors. Action "right" (dx = +5 cm) moves
    s -> s+1, "left" (dx = -5 cm) s -> max(s-1, 0). Entering n-1 ends the episode with reward
    +1; every other step costs `step_reward`. The data hold, in every non-terminal state,
    `right` of 10 transitions going right and the rest going left: behaviour mu(right|s)."""

    def __init__(self, n: int = 5, right: int = 4, step_reward: float = -0.1):
        self.n, self.step_reward = n, step_reward
        self.mu_right = right / 10
        rows = [(s, a) for s in range(n - 1) for a in [1] * right + [0] * (10 - right)]
        s = np.array([r[0] for r in rows])
        a = np.array([r[1] for r in rows])
        s2 = np.where(a == 1, s + 1, np.maximum(s - 1, 0))
        done = s2 == n - 1
        self.source = TableSource(
            {"state": self.one_hot(s)},
            np.stack([action(dx=0.05 if x else -0.05) for x in a]),
            np.where(done, 1.0, step_reward).astype(np.float32),
            (~done).astype(np.float32),
            {"state": self.one_hot(s2)})

    def one_hot(self, states) -> np.ndarray:
        return np.eye(self.n, dtype=np.float32)[np.asarray(states)]

    def next_state(self, s: int, right: bool) -> int:
        return s + 1 if right else max(s - 1, 0)

    def reward(self, s: int, right: bool) -> float:
        return 1.0 if self.next_state(s, right) == self.n - 1 else self.step_reward


def expectile(values: np.ndarray, probs: np.ndarray, tau: float) -> float:
    """The tau-expectile of a discrete distribution, by bisection on its first-order condition."""
    low, high = values.min(), values.max()
    for _ in range(100):
        v = (low + high) / 2
        slope = np.sum(probs * np.where(values > v, tau, 1 - tau) * (values - v))
        low, high = (v, high) if slope > 0 else (low, v)
    return (low + high) / 2


def iql_fixed_point(chain: Chain, gamma: float, tau: float, iterations: int = 2000):
    """Exact IQL values by dynamic programming: Q(s,a) = r + gamma V(s'), V(s) = expectile
    of Q(s, .) under the behaviour policy. Returns V (n-1,) and Q (n-1, 2) [left, right]."""
    v = np.zeros(chain.n)
    probs = np.array([1 - chain.mu_right, chain.mu_right])
    for _ in range(iterations):
        q = np.array([[chain.reward(s, a) + gamma * (chain.next_state(s, a) != chain.n - 1) *
                       v[chain.next_state(s, a)] for a in (False, True)] for s in range(chain.n - 1)])
        v[:-1] = [expectile(q[s], probs, tau) for s in range(chain.n - 1)]
    return v[:-1], q


class Scripted:
    """A deterministic scripted policy of a 3-D `state`: dx, dy, dz a smooth function of it,
    gripper closed when state[2] > 0, terminate when state[0] + state[1] > 1."""

    @staticmethod
    def act(states: np.ndarray) -> np.ndarray:
        xyz = 0.05 * np.tanh(states @ np.array([[1.5, 0.0, 0.5], [-0.5, 1.0, 0.0], [0.0, 0.5, -1.0]]))
        flags = np.stack([states[:, 2] > 0, states.sum(1) - states[:, 2] > 1], 1)
        return np.concatenate([xyz, flags], 1).astype(np.float32)

    def __init__(self, size: int = 2000, seed: int = 0):
        states = np.random.default_rng(seed).uniform(-1, 1, (size, 3)).astype(np.float32)
        self.source = TableSource({"state": states}, self.act(states), np.zeros(size, np.float32),
                                  np.ones(size, np.float32), {"state": states})


def scripted_episodes(num: int = 2, steps: int = 6, size: int = 32) -> TableSource:
    """Transitions of real ShirtGraspEnv episodes (a scripted descend-close-lift), frames
    stacked 4 deep with o_0 repeated at the start, as the data side builds them."""
    env = ShirtGraspEnv(SimConfig(image_height=size, image_width=size, settle_steps=10))
    parts = {"observations": [], "next_observations": [], "actions": [], "rewards": [], "masks": []}
    for seed in range(num):
        obs = [env.reset(seed=seed)]
        acts = [action(dz=-0.05)] * (steps // 2) + [action(gripper=1.0)] + \
               [action(dz=0.05, gripper=1.0)] * (steps - steps // 2 - 2) + [action(gripper=1.0, terminate=1.0)]
        for a in acts:
            o, _, _, _, _ = env.step({"dx": 0.0, "dy": 0.0, "dz": float(a[2]), "gripper": int(a[3]),
                                      "terminate": int(a[4])})
            obs.append(o)
        stacked = [{k: np.stack([np.asarray(obs[max(t - i, 0)][k], np.float32 if k == "gripper_closed" else None)
                                 for i in (3, 2, 1, 0)]) for k in obs[0]} for t in range(len(obs))]
        parts["observations"] += stacked[:-1]
        parts["next_observations"] += stacked[1:]
        parts["actions"] += acts
        parts["rewards"] += [-0.01] * (len(acts) - 1) + [-0.01]
        parts["masks"] += [1.0] * (len(acts) - 1) + [0.0]
    env.close()
    gather = {part: {k: np.stack([o[k] for o in parts[part]]) for k in parts[part][0]}
              for part in ("observations", "next_observations")}
    source = TableSource(gather["observations"], np.stack(parts["actions"]), np.array(parts["rewards"], np.float32),
                         np.array(parts["masks"], np.float32), gather["next_observations"])
    source.spec = env.spec  # the contract it was recorded under, as stored datasets carry it
    return source
