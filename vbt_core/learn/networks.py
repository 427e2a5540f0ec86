"""Policy, twin-Q and V heads over one shared observation encoder, or each over its own.

The paper parameterises pi, Q and V "by the same neural architecture": image encoder, features
concatenated with ee_pos and gripper_closed (and the action, for Q), then an MLP. Here the
encoder is also shared, DrQ-style: it is trained by Q's TD loss (by the likelihood in BC),
the policy and V read it through stop_gradient, and the targets read its Polyak average
(agent.py). One encoder pass per batch instead of one per network is what makes image IQL
train at ~20 steps/s on a 2-core CPU (bench/train.py). With `TrainConfig.encoders` "separate",
pi and V each have an encoder of their own (params "actor_encoder", "value_encoder"), trained
by their own losses, as the paper has it; "encoder" is then Q's alone (BC's actor's, in BC).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import flax.linen as nn
import jax
import jax.numpy as jnp

from vbt_core.learn.config import NetConfig
from vbt_core.learn.distributions import LOG_STD_MAX, LOG_STD_MIN, MixedAction, bound_logits
from vbt_core.learn.encoders import ObservationEncoder


class MLP(nn.Module):
    hidden_dims: Sequence[int]

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for dim in self.hidden_dims:
            x = nn.relu(nn.Dense(dim)(x))
        return x


class PolicyHead(nn.Module):
    """features -> MixedAction; the Gaussian's log-std is state-independent (IQL's choice)."""

    hidden_dims: Sequence[int]

    @nn.compact
    def __call__(self, features: jax.Array) -> MixedAction:
        h = MLP(self.hidden_dims)(features)
        mean = jnp.tanh(nn.Dense(3)(h))
        log_std = self.param("log_std", nn.initializers.zeros, (3,))
        log_std = jnp.broadcast_to(jnp.clip(log_std, LOG_STD_MIN, LOG_STD_MAX), mean.shape)
        return MixedAction(mean, log_std, bound_logits(nn.Dense(2)(h)))


class CriticHead(nn.Module):
    """Twin Q(features, a) -> (2, ...). Actions may carry leading sample axes, (N, B, 5):
    the features broadcast over them."""

    hidden_dims: Sequence[int]

    @nn.compact
    def __call__(self, features: jax.Array, actions: jax.Array) -> jax.Array:
        features = jnp.broadcast_to(features, (*actions.shape[:-1], features.shape[-1]))
        x = jnp.concatenate([features, actions], -1)
        return jnp.stack([nn.Dense(1)(MLP(self.hidden_dims)(x))[..., 0] for _ in range(2)])


class ValueHead(nn.Module):
    hidden_dims: Sequence[int]

    @nn.compact
    def __call__(self, features: jax.Array) -> jax.Array:
        return nn.Dense(1)(MLP(self.hidden_dims)(features))[..., 0]


@dataclass(frozen=True)
class Networks:
    """The modules of one config; their parameters live in a dict with the same names."""

    encoder: ObservationEncoder
    actor: PolicyHead
    critic: CriticHead
    value: ValueHead

    @classmethod
    def of(cls, net: NetConfig) -> "Networks":
        return cls(ObservationEncoder(net), PolicyHead(net.hidden_dims), CriticHead(net.hidden_dims),
                   ValueHead(net.hidden_dims))


def own_encoder(head: str) -> str:
    return f"{head}_encoder"


def head_features(nets: Networks, params: dict, head: str, obs, shared_features):
    """The features `head` reads of `obs`: the shared encoder's (`shared_features`, through
    stop_gradient: only Q's loss trains it), or the head's own encoder's, trained by its loss."""
    own = params.get(own_encoder(head))
    return jax.lax.stop_gradient(shared_features) if own is None else nets.encoder.apply(own, obs)
