"""The three losses every algorithm here is assembled from (jaxrl's actor.py, critic.py and
value_net.py): weighted likelihood for pi, TD regression for Q, expectile regression for V.
Each takes a head's parameters and encoder features, and returns (loss, metrics).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from vbt_core.learn.networks import Networks


def advantage_weights(advantages: jax.Array, beta: float, max_weight: float) -> jax.Array:
    """exp(beta * A) clipped at max_weight: beta multiplies (config.py says why)."""
    return jax.lax.stop_gradient(jnp.minimum(jnp.exp(beta * advantages), max_weight))


def batch_advantage_weights(advantages: jax.Array, beta: float) -> jax.Array:
    """softmax(beta * A) over the batch, times the batch size (mean 1): rlkit's AWAC, which
    normalises over the batch instead of clipping."""
    return jax.lax.stop_gradient(jax.nn.softmax(beta * advantages) * advantages.shape[0])


def actor_loss(nets: Networks, params, features, actions, weights):
    """-mean_i w_i log pi(a_i | s_i): BC with w = 1, AWAC and IQL with advantage weights."""
    log_probs = nets.actor.apply(params, features).log_prob(actions)
    loss = -(weights * log_probs).mean()
    return loss, {"actor_loss": loss, "log_prob": log_probs.mean(),
                  "weight_mean": weights.mean(), "weight_max": weights.max()}


def critic_loss(nets: Networks, params, features, actions, target_q):
    """Both Q heads regress onto the same (stopped) TD target."""
    q = nets.critic.apply(params, features, actions)
    loss = ((q - jax.lax.stop_gradient(target_q)) ** 2).mean(axis=1).sum()
    return loss, {"critic_loss": loss, "q": q.mean()}


def expectile_loss(diff: jax.Array, expectile: float) -> jax.Array:
    """|expectile - 1(diff < 0)| * diff^2. Its minimiser v of E[loss(q - v)] is the expectile
    of q: the mean at 0.5, the maximum over the data's actions as expectile -> 1."""
    return jnp.where(diff > 0, expectile, 1 - expectile) * diff**2


def value_loss(nets: Networks, params, features, target_q, expectile: float):
    """Also returns V(s) itself, which IQL's advantages reuse."""
    v = nets.value.apply(params, features)
    loss = expectile_loss(jax.lax.stop_gradient(target_q) - v, expectile).mean()
    return loss, {"value_loss": loss, "v": v.mean()}, v
