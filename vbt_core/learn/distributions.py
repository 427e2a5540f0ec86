"""The mixed action distribution: a diagonal Gaussian over normalised (dx, dy, dz) and two
Bernoulli heads, gripper and terminate; log pi(a|s) is the sum of the three parts.

As in IQL's offline policy, the Gaussian's mean is tanh-bounded but samples are not
squashed, so dataset actions on the boundary (+-1: full 5 cm steps are common) keep a finite
log-probability. Bernoulli logits are bounded softly to +-MAX_LOGIT, so log-probs of the 0/1
heads stay >= -MAX_LOGIT (about) whatever the network outputs: never -inf, never NaN.
"""

from __future__ import annotations

import flax.struct
import jax
import jax.numpy as jnp

MAX_LOGIT = 10.0
LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


def bound_logits(raw: jax.Array) -> jax.Array:
    return MAX_LOGIT * jnp.tanh(raw / MAX_LOGIT)


@flax.struct.dataclass
class MixedAction:
    """Batch of distributions over normalised actions (..., 5): xyz in [-1, 1], then 0/1 twice."""

    mean: jax.Array  # (..., 3)
    log_std: jax.Array  # (..., 3)
    logits: jax.Array  # (..., 2), already bounded

    def log_prob(self, actions: jax.Array) -> jax.Array:
        xyz, flags = actions[..., :3], actions[..., 3:]
        z = (xyz - self.mean) * jnp.exp(-self.log_std)
        gaussian = -0.5 * z**2 - self.log_std - 0.5 * jnp.log(2 * jnp.pi)
        bernoulli = flags * jax.nn.log_sigmoid(self.logits) + (1 - flags) * jax.nn.log_sigmoid(-self.logits)
        return gaussian.sum(-1) + bernoulli.sum(-1)

    def mode(self) -> jax.Array:
        return jnp.concatenate([self.mean, (self.logits > 0).astype(self.mean.dtype)], -1)

    def sample(self, key: jax.Array, num: int | None = None) -> jax.Array:
        """One action per distribution, or (num, ...) of them; xyz clipped to [-1, 1]."""
        shape = self.mean.shape[:-1] if num is None else (num, *self.mean.shape[:-1])
        normal_key, flag_key = jax.random.split(key)
        noise = jax.random.normal(normal_key, (*shape, 3))
        xyz = jnp.clip(self.mean + jnp.exp(self.log_std) * noise, -1, 1)
        flags = jax.random.bernoulli(flag_key, jax.nn.sigmoid(self.logits), (*shape, 2))
        return jnp.concatenate([xyz, flags.astype(xyz.dtype)], -1)

    @property
    def flag_probs(self) -> jax.Array:
        """P(gripper closed), P(terminate): (..., 2)."""
        return jax.nn.sigmoid(self.logits)
