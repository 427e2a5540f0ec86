"""Behaviour cloning: maximum likelihood of the dataset's actions; the likelihood also
trains the encoder (there is no critic)."""

from __future__ import annotations

import jax.numpy as jnp

from vbt_core.learn.learner import Update
from vbt_core.learn.losses import actor_loss
from vbt_core.learn.networks import Networks


def loss(params, target, batch, key, config):
    nets = Networks.of(config.network)
    features = nets.encoder.apply(params["encoder"], batch["observations"])
    return actor_loss(nets, params["actor"], features, batch["actions"], jnp.ones_like(batch["rewards"]))


update = Update(loss, reads_next=False)
