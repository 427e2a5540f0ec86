"""A trained agent for inference: batches in the data source's format (uint8 stacked frames at
any stored size, ee_pos, gripper_closed), actions in env units (metres, 0/1).

    model = load_model("runs/iql-0")          # latest checkpoint
    model.q(obs, actions), model.v(obs), model.pi(obs), model.act(obs)

The functions are jitted once per config (static), so models of one config, e.g. the
checkpoints of one run, share their compiled code.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from vbt_core.contract import MAX_DELTA, EnvSpec
from vbt_core.learn.algorithms import ALGORITHMS
from vbt_core.learn.checkpoint import Checkpoints
from vbt_core.learn.config import TrainConfig
from vbt_core.learn.keys import new_key
from vbt_core.learn.networks import Networks, own_encoder
from vbt_core.learn.preprocess import denormalise_actions, normalise_actions, prepare_observations

V_SAMPLES = 16  # draws from pi for AWAC's V = E_pi Q

inference = partial(jax.jit, static_argnames="config")


def _features(params, obs, config, head: str = "critic"):
    """What `head` reads: its own encoder's features where it has one, else the shared encoder's."""
    encoder = params.get(own_encoder(head), params["encoder"])
    return Networks.of(config.network).encoder.apply(encoder, prepare_observations(obs, config.network.image_size))


def _pi(params, obs, config):
    return Networks.of(config.network).actor.apply(params["actor"], _features(params, obs, config, "actor"))


@inference
def _q(params, obs, actions, config):
    nets = Networks.of(config.network)
    return nets.critic.apply(params["critic"], _features(params, obs, config), normalise_actions(actions)).min(0)


@inference
def _v(params, obs, config):
    nets = Networks.of(config.network)
    if "value" in params:
        return nets.value.apply(params["value"], _features(params, obs, config, "value"))
    draws = nets.actor.apply(params["actor"], _features(params, obs, config, "actor")).sample(new_key(0), V_SAMPLES)
    return nets.critic.apply(params["critic"], _features(params, obs, config), draws).min(0).mean(0)


@inference
def _policy(params, obs, config):
    dist = _pi(params, obs, config)
    return dist.mean, dist.log_std, dist.flag_probs


@inference
def _log_prob(params, obs, actions, config):
    return _pi(params, obs, config).log_prob(normalise_actions(actions))


@inference
def _act(params, obs, key, config):
    dist = _pi(params, obs, config)
    return denormalise_actions(dist.mode() if key is None else dist.sample(key))


@inference
def _act_rows(params, obs, count, config):
    """The mode of pi for rows 0..count-1 of `obs`, one row at a time in a loop, each as a batch
    of one: a row's action is the same whatever the count and whatever the other rows hold
    (a batched call rounds a row differently under another batch shape)."""
    def one(i, actions):
        row = jax.tree.map(lambda x: jax.lax.dynamic_slice_in_dim(x, i, 1), obs)
        return actions.at[i].set(denormalise_actions(_pi(params, row, config).mode())[0])
    rows = jax.tree.leaves(obs)[0].shape[0]
    return jax.lax.fori_loop(0, count, one, jnp.zeros((rows, 5), jnp.float32))


class Model:
    def __init__(self, config: TrainConfig, params: dict, step: int = 0, env: EnvSpec | None = None,
                 target: dict | None = None):
        """env: the contract of the data it learned from (None for data that did not say).
        target: the target network (Agent.target: Polyak-averaged encoder and critic); q()
        reads it where the algorithm's advantage does (IQL), so the Q shown is the Q that
        steered the policy. v() reads the online parameters, as the advantage does."""
        self.config, self.params, self.step, self.env = config, params, step, env
        self._static = config.learning_part()  # runs of different lengths share compiled code
        steering = ALGORITHMS[config.algo].advantage_critic == "target" and target is not None
        self._q_params = {**params, **target} if steering else params

    @property
    def algo(self) -> str:
        return self.config.algo

    def _needs(self, head: str, what: str) -> None:
        if head not in ALGORITHMS[self.algo].heads:
            raise ValueError(f"{what}: this checkpoint was trained with {self.algo}, which learns no {head}")

    def q(self, obs: dict, actions: np.ndarray) -> np.ndarray:
        """min of the twin Q(s, a), (B,), of the network the advantage reads."""
        self._needs("critic", "q")
        return np.asarray(_q(self._q_params, obs, actions, self._static))

    def v(self, obs: dict) -> np.ndarray:
        """V(s), (B,): IQL's value network; for AWAC, E_pi Q from V_SAMPLES draws."""
        self._needs("critic", "v")
        return np.asarray(_v(self.params, obs, self._static))

    def pi(self, obs: dict) -> dict[str, np.ndarray]:
        """The policy in env units: mean and std of dx, dy, dz (metres), P(gripper closed), P(terminate)."""
        mean, log_std, probs = (np.asarray(x) for x in _policy(self.params, obs, self._static))
        return {"mean": mean * MAX_DELTA, "std": np.exp(log_std) * MAX_DELTA,
                "gripper_prob": probs[..., 0], "terminate_prob": probs[..., 1]}

    def log_prob(self, obs: dict, actions: np.ndarray) -> np.ndarray:
        """log pi(a|s) of env-unit actions (B, 5), in the normalised action space."""
        return np.asarray(_log_prob(self.params, obs, actions, self._static))

    def act(self, obs: dict, key: jax.Array | None = None) -> np.ndarray:
        """(B, 5) actions: the mode of pi, or a draw when a key (keys.new_key) is given."""
        return np.asarray(_act(self.params, obs, key, self._static))

    def act_rows(self, obs: dict, count: int) -> np.ndarray:
        """(B, 5): the mode of pi for the first `count` rows, each row computed on its own (the
        rest zeros), so that a row's action does not depend on `count`, B or the other rows
        (tests/core/learn/test_learn_train.py holds act_batch to it)."""
        return np.asarray(_act_rows(self.params, obs, count, self._static))


def load_model(workdir: str | Path, step: int | None = None) -> Model:
    """The model at `step` (default: latest) of a training workdir."""
    checkpoints = Checkpoints(workdir, create=False)
    try:
        agent, meta = checkpoints.restore(step)
    finally:
        checkpoints.close()
    env = meta.get("env")
    return Model(TrainConfig.from_dict(meta["config"]), jax.device_get(agent.params), meta["step"],
                 None if env is None else EnvSpec.from_dict(env), jax.device_get(agent.target))
