"""Observation encoders: each camera's stacked frames through its own ResNet, every other
entry (ee_pos, gripper_closed, or a `state` vector in tests) flattened beside them. Vector
observations thus use the same networks and updates, with an MLP as their only encoder.
"""

from __future__ import annotations

import flax.linen as nn
import jax
import jax.numpy as jnp

from vbt_core.learn.config import NetConfig


class ResidualBlock(nn.Module):
    """Pre-activation basic block (He et al. 2016, identity mappings)."""

    channels: int

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        y = nn.Conv(self.channels, (3, 3))(nn.relu(x))
        y = nn.Conv(self.channels, (3, 3))(nn.relu(y))
        return x + y


class ResNetEncoder(nn.Module):
    """Prepared frames (B, H, W, T, 3) in [0, 1] -> (B, feature_dim) in [-1, 1].

    Frames are stacked on the channel axis (early fusion). Each stage halves the resolution
    with a stride-2 3x3 conv, then adds its residual blocks; with the patch stem the first
    stage's is a linear map of each 2x2 patch instead (a 2x2 stride-2 conv, as a matmul).
    Features are projected, layer-normalised and squashed by tanh, which keeps critics
    stable when trained from scratch (DrQ, jaxrl2's pixel learners).
    """

    net: NetConfig

    @nn.compact
    def __call__(self, frames: jax.Array) -> jax.Array:
        b, h, w, t, c = frames.shape
        x = frames.reshape(b, h, w, t * c) - 0.5
        for i, (channels, blocks) in enumerate(zip(self.net.channels, self.net.blocks)):
            if i == 0 and self.net.stem == "patch":
                x = nn.Dense(channels, name="stem")(space_to_depth(x))
            else:
                x = nn.Conv(channels, (3, 3), strides=2)(x if i == 0 else nn.relu(x))
            for _ in range(blocks):
                x = ResidualBlock(channels)(x)
        x = nn.relu(x).reshape(b, -1)
        return jnp.tanh(nn.LayerNorm()(nn.Dense(self.net.feature_dim)(x)))


def space_to_depth(x: jax.Array) -> jax.Array:
    """(B, H, W, C) -> (B, H/2, W/2, 4C): each 2x2 patch's pixels side by side."""
    b, h, w, c = x.shape
    return x.reshape(b, h // 2, 2, w // 2, 2, c).transpose(0, 1, 3, 2, 4, 5).reshape(b, h // 2, w // 2, 4 * c)


class ObservationEncoder(nn.Module):
    """dict of prepared observations -> (B, F): cameras encoded, vectors flattened, concatenated."""

    net: NetConfig

    @nn.compact
    def __call__(self, obs: dict[str, jax.Array]) -> jax.Array:
        parts = []
        for key in sorted(obs):
            x = obs[key]
            if x.ndim == 5:
                parts.append(ResNetEncoder(self.net, name=f"{key}_encoder")(x))
            else:
                parts.append(x.reshape(x.shape[0], -1))
        return jnp.concatenate(parts, axis=-1)
