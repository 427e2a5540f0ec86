"""The learner's whole state as one pytree: what the jitted updates take and return, and
what a checkpoint holds. Parameters are one dict, {"encoder", "actor", and "critic" and
"value" where the algorithm learns them}, under one Adam. Algorithms with a critic keep a
target network beside them: the Polyak average of the encoder and the critic together, as
jaxrl2's pixel IQL averages its whole critic, so that targets never move with the online
encoder.
"""

from __future__ import annotations

from functools import partial

import flax.struct
import jax
import optax
from flax.training.train_state import TrainState

from vbt_core.learn.algorithms import ALGORITHMS
from vbt_core.learn.config import TrainConfig
from vbt_core.learn.keys import new_key, pack
from vbt_core.learn.networks import Networks, own_encoder
from vbt_core.learn.preprocess import prepare_observations
from vbt_core.learn.source import example_observations

TARGET = ("encoder", "critic")  # what the target network averages

@flax.struct.dataclass
class Agent:
    state: TrainState  # params, Adam state, step
    target: dict | None  # Polyak average of the TARGET parts of params (learner.py)
    rng: jax.Array  # raw key data (keys.py)

    @property
    def params(self) -> dict:
        return self.state.params


@partial(jax.jit, static_argnames="config")
def init_params(config: TrainConfig, obs: dict, key: jax.Array) -> dict:
    """Parameters of the encoder and of the algorithm's heads (jitted: flax's eager init
    dispatches hundreds of small ops, each compiled on its own)."""
    nets = Networks.of(config.network)
    obs = prepare_observations(obs, config.network.image_size)
    keys = dict(zip(("encoder", "actor", "critic", "value"), jax.random.split(key, 4)))
    params = {"encoder": nets.encoder.init(keys["encoder"], obs)}
    features = nets.encoder.apply(params["encoder"], obs)
    heads = {"actor": (features,), "critic": (features, jax.numpy.zeros((1, 5))), "value": (features,)}
    algo_heads = ALGORITHMS[config.algo].heads
    for name in algo_heads:
        params[name] = getattr(nets, name).init(keys[name], *heads[name])
        if config.encoders == "separate" and "critic" in algo_heads and name != "critic":
            params[own_encoder(name)] = nets.encoder.init(jax.random.fold_in(keys[name], 1), obs)
    return params


def create_agent(config: TrainConfig, spec: dict) -> Agent:
    """Fresh parameters and Adam state for `config.algo`, shaped by the observation spec."""
    rng, key = jax.random.split(new_key(config.seed))
    params = init_params(config.learning_part(), example_observations(spec), key)
    state = TrainState.create(apply_fn=None, params=params, tx=optax.adam(config.lr))
    return Agent(state=state, target=target_part(params) if "critic" in params else None, rng=pack(rng))


def target_part(params: dict) -> dict:
    """The parameters the target network averages: the encoder and the critic."""
    return {name: params[name] for name in TARGET}
