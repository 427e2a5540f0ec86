"""A trained agent for inference: batches in the data source's format (uint8 stacked frames at
any stored size, ee_pos, gripper_closed), actions in env units (metres, 0/1).

    model = load_model("runs/iql-0")          # latest checkpoint
    model.q(obs, actions), model.v(obs), model.pi(obs), model.act(obs)
"""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np

from vbt_core.learn.agent import HEADS
from vbt_core.learn.checkpoint import Checkpoints
from vbt_core.learn.config import TrainConfig
from vbt_core.learn.keys import new_key
from vbt_core.learn.networks import Networks
from vbt_core.learn.preprocess import MAX_DELTA, denormalise_actions, normalise_actions, prepare_observations

V_SAMPLES = 16  # draws from pi for AWAC's V = E_pi Q


class Model:
    def __init__(self, config: TrainConfig, params: dict, step: int = 0):
        self.config, self.params, self.step = config, params, step
        nets, size = Networks.of(config.network), config.network.image_size

        def features(p, obs):
            return nets.encoder.apply(p["encoder"], prepare_observations(obs, size))

        def q(p, obs, actions):
            return nets.critic.apply(p["critic"], features(p, obs), normalise_actions(actions)).min(0)

        def v(p, obs):
            f = features(p, obs)
            if "value" in p:
                return nets.value.apply(p["value"], f)
            draws = nets.actor.apply(p["actor"], f).sample(new_key(0), V_SAMPLES)
            return nets.critic.apply(p["critic"], f, draws).min(0).mean(0)

        def pi(p, obs):
            return nets.actor.apply(p["actor"], features(p, obs))

        def act(p, obs, key):
            dist = pi(p, obs)
            return denormalise_actions(dist.mode() if key is None else dist.sample(key))

        self._q, self._v, self._pi, self._act = (jax.jit(f) for f in (q, v, pi, act))
        self._log_prob = jax.jit(lambda p, obs, a: pi(p, obs).log_prob(normalise_actions(a)))

    @property
    def algo(self) -> str:
        return self.config.algo

    def _needs(self, head: str, what: str) -> None:
        if head not in HEADS[self.algo]:
            raise ValueError(f"{what}: this checkpoint was trained with {self.algo}, which learns no {head}")

    def q(self, obs: dict, actions: np.ndarray) -> np.ndarray:
        """min of the twin Q(s, a), (B,)."""
        self._needs("critic", "q")
        return np.asarray(self._q(self.params, obs, actions))

    def v(self, obs: dict) -> np.ndarray:
        """V(s), (B,): IQL's value network; for AWAC, E_pi Q from V_SAMPLES draws."""
        self._needs("critic", "v")
        return np.asarray(self._v(self.params, obs))

    def pi(self, obs: dict) -> dict[str, np.ndarray]:
        """The policy in env units: mean and std of dx, dy, dz (metres), P(gripper closed), P(terminate)."""
        dist = self._pi(self.params, obs)
        probs = np.asarray(dist.flag_probs)
        return {"mean": np.asarray(dist.mean) * MAX_DELTA, "std": np.exp(np.asarray(dist.log_std)) * MAX_DELTA,
                "gripper_prob": probs[..., 0], "terminate_prob": probs[..., 1]}

    def log_prob(self, obs: dict, actions: np.ndarray) -> np.ndarray:
        """log pi(a|s) of env-unit actions (B, 5), in the normalised action space."""
        return np.asarray(self._log_prob(self.params, obs, actions))

    def act(self, obs: dict, key: jax.Array | None = None) -> np.ndarray:
        """(B, 5) actions: the mode of pi, or a draw when a key (keys.new_key) is given."""
        return np.asarray(self._act(self.params, obs, key))


def load_model(workdir: str | Path, step: int | None = None) -> Model:
    """The model at `step` (default: latest) of a training workdir."""
    checkpoints = Checkpoints(workdir, create=False)
    try:
        agent, meta = checkpoints.restore(step)
    finally:
        checkpoints.close()
    return Model(TrainConfig.from_dict(meta["config"]), jax.device_get(agent.params), meta["step"])

