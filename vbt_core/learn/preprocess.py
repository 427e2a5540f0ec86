"""From the stored batch to network inputs, on device: frames resized and scaled to [0, 1],
actions normalised to [-1, 1]. The same functions run in training and in the inference
functions, so a model sees at test time exactly what it saw in training (minus augmentation).
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp

from vbt_core.contract import MAX_DELTA


def is_frames(x) -> bool:
    return x.dtype == jnp.uint8


@partial(jax.jit, static_argnames="size")
def downsample_frames(frames: jax.Array, size: int) -> jax.Array:
    """uint8 (..., H, W, 3) -> uint8 (..., size, size, 3), area-averaged and rounded.

    The project's one resize: training applies it once to a dataset's frames (source.py),
    inference to every observation (prepare_observations), so both see the same pixels.
    An integer factor is a box average (exact area resampling) written as a sum of strided
    slices, which XLA fuses into one pass (a reshape-mean took 18x longer here). Other
    sizes go through an antialiased linear resize.
    """
    *lead, h, w, c = frames.shape
    if (h, w) == (size, size):
        return frames
    x = frames.astype(jnp.float32)
    if h % size == 0 and w % size == 0:
        fh, fw = h // size, w // size
        x = sum(x[..., i::fh, j::fw, :] for i in range(fh) for j in range(fw)) / (fh * fw)
    else:
        x = jax.image.resize(x, (*lead, size, size, c), method="linear", antialias=True)
    return jnp.clip(jnp.round(x), 0, 255).astype(jnp.uint8)


def resize_frames(frames: jax.Array, size: int) -> jax.Array:
    """uint8 (B, T, H, W, 3) -> float32 (B, size, size, T, 3) in [0, 1]: the prepared layout,
    where a sample's frames sit side by side on the channel axes (what the encoder and the
    augmentations read, without transposing again)."""
    return downsample_frames(frames, size).transpose(0, 2, 3, 1, 4).astype(jnp.float32) / 255.0


def prepare_observations(obs: dict, image_size: int) -> dict[str, jax.Array]:
    return {key: resize_frames(x, image_size) if is_frames(x) else jnp.asarray(x, jnp.float32)
            for key, x in obs.items()}


def normalise_actions(actions: jax.Array) -> jax.Array:
    """(B, 5) env actions -> dx, dy, dz / MAX_DELTA clipped to [-1, 1], gripper, terminate."""
    actions = jnp.asarray(actions, jnp.float32)
    return jnp.concatenate([jnp.clip(actions[..., :3] / MAX_DELTA, -1, 1), actions[..., 3:]], -1)


def denormalise_actions(actions: jax.Array) -> jax.Array:
    return jnp.concatenate([actions[..., :3] * MAX_DELTA, actions[..., 3:]], -1)


@partial(jax.jit, static_argnames="image_size")
def prepare_batch(batch: dict, image_size: int) -> dict:
    """Frames resized into the prepared layout, actions normalised, everything float32."""
    out = {key: prepare_observations(batch[key], image_size)
           for key in ("observations", "next_observations") if key in batch}
    out["actions"] = normalise_actions(batch["actions"])
    out.update({key: jnp.asarray(batch[key], jnp.float32) for key in ("rewards", "masks")})
    return out
