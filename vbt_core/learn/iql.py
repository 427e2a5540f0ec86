"""Implicit Q-learning (Kostrikov et al. 2021):

- V(s) by expectile regression onto min of the twin target Q(s, a), a from the data;
- Q(s, a) by TD onto r + gamma * mask * V(s');
- pi by likelihood weighted with exp(beta * (Q_target(s, a) - V(s))), clipped at max_weight;
- the target network (encoder and critic) soft-updated towards them (learner.py).

Only dataset actions are ever evaluated. The three losses are summed and stepped together
from the same parameters (the authors' code steps V, then Q and pi with the new V: one step
of lag, same fixed point). The online encoder is trained by Q's TD loss alone; V and pi
read its features through stop_gradient (README.md says why); with encoders "separate", V
and pi each read an encoder of their own, trained by their own losses (networks.py). The
target Q reads the target network; V(s') reads s' through V's online encoder, the one V is
trained on.
"""

from __future__ import annotations

import jax

from vbt_core.learn.learner import Update
from vbt_core.learn.losses import actor_loss, advantage_weights, critic_loss, value_loss
from vbt_core.learn.networks import Networks, head_features, own_encoder


def targets(params, target, batch, key, config):
    """(min twin target Q(s, a), r + gamma * mask * V(s')): what V's expectile, the advantage
    and Q's TD regress onto. The target Q reads the target network (encoder and critic). V
    has no target copy (the authors' code) and is trained on the online encoder's features,
    so V(s') reads s' through the online encoder too, stop-gradient, as the pixel IQL
    reference does; reading it through the target encoder applied V's head to features it
    was never fitted on. Constants to the losses (losses.py stops their gradients)."""
    nets = Networks.of(config.network)
    features = nets.encoder.apply(target["encoder"], batch["observations"])
    value_encoder = params.get(own_encoder("value"), params["encoder"])
    next_features = jax.lax.stop_gradient(nets.encoder.apply(value_encoder, batch["next_observations"]))
    target_q = nets.critic.apply(target["critic"], features, batch["actions"]).min(0)
    next_v = nets.value.apply(params["value"], next_features)
    return target_q, batch["rewards"] + config.gamma * batch["masks"] * next_v


def loss(params, target, batch, key, config):
    nets = Networks.of(config.network)
    target_q, td_target = targets(params, target, batch, key, config)
    obs, actions = batch["observations"], batch["actions"]
    features = nets.encoder.apply(params["encoder"], obs)

    v_features = head_features(nets, params, "value", obs, features)
    v_loss, v_info, v = value_loss(nets, params["value"], v_features, target_q, config.expectile)
    q_loss, q_info = critic_loss(nets, params["critic"], features, actions, td_target)

    advantages = target_q - v  # advantage_weights stops the gradient
    weights = advantage_weights(advantages, config.beta, config.max_weight)
    pi_features = head_features(nets, params, "actor", obs, features)
    pi_loss, pi_info = actor_loss(nets, params["actor"], pi_features, actions, weights)
    return v_loss + q_loss + pi_loss, {**v_info, **q_info, **pi_info, "advantage": advantages.mean()}


update = Update(loss)
