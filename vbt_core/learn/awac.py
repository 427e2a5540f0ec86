"""AWAC (Nair et al. 2020): an actor-critic whose critic evaluates the current policy.

- Q(s, a) by TD onto r + gamma * mask * min target Q(s', a'), a' ~ pi(s');
- pi by likelihood weighted with exp(beta * (Q(s, a) - V(s))), V(s) = E_{a~pi} Q(s, a)
  estimated from `awac_samples` draws, clipped at max_weight, or (awac_weights="batch",
  rlkit's default) normalised over the batch: softmax(beta * A) times the batch size;
- the target network (encoder and critic) soft-updated towards them (learner.py).

The losses are summed and stepped together. The online encoder is trained by the Q loss;
pi reads its features through stop_gradient, or, with encoders "separate", an encoder of its
own trained by its loss (networks.py). `targets` reads the target encoder (and pi's own
encoder for a' ~ pi(s'), where it has one).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from vbt_core.learn.learner import Update
from vbt_core.learn.losses import actor_loss, advantage_weights, batch_advantage_weights, critic_loss
from vbt_core.learn.networks import Networks, head_features, own_encoder


def targets(params, target, batch, key, config):
    """The TD target r + gamma * mask * min target Q(s', a'), a' ~ pi(s'), with s' through
    the target encoder only: pi draws a' from those features too (they feed nothing but the
    target), so s' costs one encoder pass. A constant to the loss (losses.py stops it)."""
    nets = Networks.of(config.network)
    next_features = nets.encoder.apply(target["encoder"], batch["next_observations"])
    pi_features = next_features
    if own_encoder("actor") in params:
        pi_features = nets.encoder.apply(params[own_encoder("actor")], batch["next_observations"])
    next_actions = nets.actor.apply(params["actor"], pi_features).sample(key)
    next_q = nets.critic.apply(target["critic"], next_features, next_actions).min(0)
    return batch["rewards"] + config.gamma * batch["masks"] * next_q


def loss(params, target, batch, key, config):
    nets = Networks.of(config.network)
    next_key, pi_key = jax.random.split(key)
    td_target = targets(params, target, batch, next_key, config)
    features = nets.encoder.apply(params["encoder"], batch["observations"])
    fixed = jax.lax.stop_gradient(features)
    actions = batch["actions"]
    pi_features = head_features(nets, params, "actor", batch["observations"], features)
    pi = nets.actor.apply(params["actor"], pi_features)
    q_loss, q_info = critic_loss(nets, params["critic"], features, actions, td_target)

    # Q at the data's action and at `awac_samples` draws from pi: (1 + N, B).
    pi_actions = jax.lax.stop_gradient(pi.sample(pi_key, config.awac_samples))
    q = nets.critic.apply(params["critic"], fixed, jnp.concatenate([actions[None], pi_actions])).min(0)
    advantages = q[0] - q[1:].mean(0)
    weights = (batch_advantage_weights(advantages, config.beta) if config.awac_weights == "batch"
               else advantage_weights(advantages, config.beta, config.max_weight))
    pi_loss, pi_info = actor_loss(nets, params["actor"], pi_features, actions, weights)
    return q_loss + pi_loss, {**q_info, **pi_info, "v": q[1:].mean(), "advantage": advantages.mean()}


update = Update(loss)
