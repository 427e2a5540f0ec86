"""Implicit Q-learning (Kostrikov et al. 2021):

- V(s) by expectile regression onto min of the twin target Q(s, a), a from the data;
- Q(s, a) by TD onto r + gamma * mask * V(s');
- pi by likelihood weighted with exp(beta * (Q_target(s, a) - V(s))), clipped at max_weight;
- target Q soft-updated towards Q (learner.py).

Only dataset actions are ever evaluated. The three losses are summed and stepped together
from the same parameters (the authors' code steps V, then Q and pi with the new V: one step
of lag, same fixed point). The encoder is trained by the Q and V losses; pi, and the targets,
read its features through stop_gradient.
"""

from __future__ import annotations

import jax

from vbt_core.learn.learner import Update
from vbt_core.learn.losses import actor_loss, advantage_weights, critic_loss, value_loss
from vbt_core.learn.networks import Networks


def loss(params, target_critic, batch, key, config):
    nets = Networks.of(config.network)
    features = nets.encoder.apply(params["encoder"], batch["observations"])
    fixed = jax.lax.stop_gradient(features)
    next_features = jax.lax.stop_gradient(nets.encoder.apply(params["encoder"], batch["next_observations"]))
    actions = batch["actions"]

    target_q = nets.critic.apply(target_critic, fixed, actions).min(0)
    v_loss, v_info, v = value_loss(nets, params["value"], features, target_q, config.expectile)

    next_v = nets.value.apply(params["value"], next_features)
    td_target = batch["rewards"] + config.gamma * batch["masks"] * next_v
    q_loss, q_info = critic_loss(nets, params["critic"], features, actions, td_target)

    advantages = target_q - v  # advantage_weights stops the gradient
    weights = advantage_weights(advantages, config.beta, config.max_weight)
    pi_loss, pi_info = actor_loss(nets, params["actor"], fixed, actions, weights)
    return v_loss + q_loss + pi_loss, {**v_info, **q_info, **pi_info, "advantage": advantages.mean()}


update = Update(loss)
