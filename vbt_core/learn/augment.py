"""Image augmentations, on device: one random draw per sample and camera, shared by the 4
stacked frames of that sample so that motion between frames stays real.

The paper augments "aggressively" to train encoders from scratch on ~10k steps of data:
brightness, sharpness, colour, contrast, artificial shadows, rotation and cropping. dm-pix's
HSV saturation and hue (5x), affine rotation (200x) and blur (30x) cost too much under vmap
on a CPU, so those are written here: a 3x3 colour matrix, one gather-based warp for rotation
and crop (matching pix.rotate), PIL's smoothing filter as window sums. Brightness and
contrast are dm-pix's, composed with the colour matrix into one affine map. Tests check each
against dm-pix or PIL. The shadow is a soft-edged dark half-plane.

Frames are prepared frames: float (B, H, W, T, 3) in [0, 1] (preprocess.py).
Each augmentation can be turned off (strength 0 in AugmentConfig).
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from vbt_core.learn.config import AugmentConfig

GEOMETRY = ("rotation", "crop")
SHARPNESS = ("sharpness",)
COLOURS = ("brightness", "contrast", "saturation", "hue", "shadow")


def augment(key: jax.Array, obs: dict[str, jax.Array], config: AugmentConfig) -> dict[str, jax.Array]:
    """Augment every frames entry (ndim 5) of the flat dict `obs`; vectors pass through.
    Every sample of every entry gets its own draws.

    Three jitted stages (STAGES: geometry, sharpness, colours), each with one random op for
    all draws and all entries. Keep them separate jits (do not jit `augment` as a whole):
    XLA's CPU compiler drops optimization barriers and fuses producers into every consumer,
    so in one program the blur's reads each redid the four-corner gather (and the resize
    before it), 5-15x slower, and the colour map's three reads of each pixel redid the blur
    (sharpness and colours in one jit: 19-24 ms against 4.4 + 2.6 apart, one thread).
    """
    frames = {k: x for k, x in obs.items() if x.ndim == 5}
    for stage in enabled_stages(config) if frames else ():
        frames = stage(key, frames, config)
    return {**obs, **frames}


def enabled_stages(config: AugmentConfig) -> list:
    """The STAGES with at least one augmentation turned on, in order."""
    return [stage for names, stage in STAGES if any(getattr(config, f) for f in names)]


def _per_sample(fn, num_draws: int, stream: int):
    """A jitted stage applying fn(u, frames, config) to each sample of each entry, u: its
    uniform draws. Keys are derived inside the jit: eager key ops cost ~10 ms each here."""

    @partial(jax.jit, static_argnames="config")
    def stage(key, frames: dict, config: AugmentConfig) -> dict:
        batch = next(iter(frames.values())).shape[0]
        draws = jax.random.uniform(jax.random.fold_in(key, stream), (len(frames), batch, num_draws))
        return {n: jax.vmap(fn, in_axes=(0, 0, None))(u, frames[n], config) for n, u in zip(frames, draws)}

    return stage


def draw(u: jax.Array, half_width: float, centre: float = 0.0) -> jax.Array:
    """A uniform in [0, 1) mapped to [centre - half_width, centre + half_width)."""
    return centre + half_width * (2 * u - 1)


def geometry_sample(u: jax.Array, x: jax.Array, config: AugmentConfig) -> jax.Array:
    """(H, W, T, 3): one rotation and one crop shift for all T frames."""
    h, w = x.shape[:2]
    shift = jnp.round(jnp.stack([draw(u[1], config.crop * h), draw(u[2], config.crop * w)]))
    return warp(x, jnp.deg2rad(draw(u[0], config.rotation)), shift)


def sharpness_sample(u: jax.Array, x: jax.Array, config: AugmentConfig) -> jax.Array:
    """(H, W, T, 3): one sharpness draw for all T frames."""
    return adjust_sharpness(x, draw(u[0], config.sharpness, 1.0))


def colour_sample(u: jax.Array, x: jax.Array, config: AugmentConfig) -> jax.Array:
    """(H, W, T, 3): one draw of each colour augmentation for all T frames.

    In order: brightness, contrast, saturation and hue, shadow, then one clip. Brightness to
    hue are affine in the colour, so they are composed into one map y = A v + o per sample
    (colour_affine); XLA ran the ops one by one 35% slower.
    """
    if any((config.brightness, config.contrast, config.saturation, config.hue)):
        matrix, offset = colour_affine(x.mean(axis=(0, 1)), draw(u[0], config.brightness),
                                       draw(u[1], config.contrast, 1.0),
                                       colour_matrix(draw(u[2], config.saturation, 1.0), draw(u[3], config.hue)))
        x = mix_colours(x, matrix) + offset
    if config.shadow:
        x = add_shadow(x, config.shadow * u[4], 2 * jnp.pi * u[5], draw(u[6], 0.5))
    return jnp.clip(x, 0, 1)


def colour_affine(mean: jax.Array, brightness: jax.Array, contrast: jax.Array,
                  matrix: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(A, o) with A v + o = matrix @ pix.adjust_contrast(pix.adjust_brightness(v, brightness),
    contrast), for frames v whose per-frame, per-channel mean is `mean` (T, 3): dm-pix's
    contrast scales about that mean."""
    offset = ((1 - contrast) * mean + brightness) @ matrix.T
    return contrast * matrix, offset


STAGES = ((GEOMETRY, _per_sample(geometry_sample, 3, stream=0)),
          (SHARPNESS, _per_sample(sharpness_sample, 1, stream=1)),
          (COLOURS, _per_sample(colour_sample, 7, stream=2)))


def warp(x: jax.Array, angle: jax.Array, shift: jax.Array) -> jax.Array:
    """Rotate about the centre by `angle` (radians, counter-clockwise as pix.rotate), then
    translate by `shift` pixels (DrQ's pad-and-crop: edges repeated); bilinear.

    Gathers whole pixels (T x 3 values) at 4 corners, where pix.affine_transform
    interpolates in 3-D over every value: ~200x faster on CPU.
    """
    h, w, t, c = x.shape
    table = x.reshape(h * w, t * c)
    ys, xs = jnp.meshgrid(jnp.arange(h, dtype=jnp.float32), jnp.arange(w, dtype=jnp.float32), indexing="ij")
    cy, cx = (h - 1) / 2, (w - 1) / 2
    ys, xs = ys - cy - shift[0], xs - cx - shift[1]
    cos, sin = jnp.cos(angle), jnp.sin(angle)
    sy = jnp.clip(cos * ys + sin * xs + cy, 0, h - 1)
    sx = jnp.clip(-sin * ys + cos * xs + cx, 0, w - 1)
    y0, x0 = jnp.floor(sy), jnp.floor(sx)
    wy, wx = (sy - y0)[..., None], (sx - x0)[..., None]
    y0, x0 = y0.astype(jnp.int32), x0.astype(jnp.int32)
    y1, x1 = jnp.minimum(y0 + 1, h - 1), jnp.minimum(x0 + 1, w - 1)

    def at(yy, xx):
        return table[(yy * w + xx).reshape(-1)].reshape(h, w, t * c)

    out = ((at(y0, x0) * (1 - wx) + at(y0, x1) * wx) * (1 - wy)
           + (at(y1, x0) * (1 - wx) + at(y1, x1) * wx) * wy)
    return out.reshape(x.shape)


def adjust_sharpness(x: jax.Array, factor: jax.Array) -> jax.Array:
    """PIL's ImageEnhance.Sharpness: blend from a blurred copy (factor 0) through the image (1)."""
    blurred = blur(x)
    return blurred + factor * (x - blurred)


def blur(x: jax.Array) -> jax.Array:
    """PIL's SMOOTH filter ([[1, 1, 1], [1, 5, 1], [1, 1, 1]] / 13) over (H, W), renormalised
    at the edges: two separable 3-tap window sums. XLA's CPU depthwise conv (as in
    pix.gaussian_blur) took 30x longer here, and matmuls or shifted slices twice as long."""

    def window_sum(y, axis):
        window = [1] * y.ndim
        window[axis] = 3
        return jax.lax.reduce_window(y, 0.0, jax.lax.add, window, [1] * y.ndim, "SAME")

    def taps(n):  # pixels under a 3-wide window centred on each position
        return np.minimum(np.minimum(np.arange(n) + 2, n - np.arange(n) + 1), 3)

    weight = np.outer(taps(x.shape[0]), taps(x.shape[1])) + 4
    return (window_sum(window_sum(x, 0), 1) + 4 * x) / weight.reshape(*weight.shape, *[1] * (x.ndim - 2))


LUMA = jnp.array([0.299, 0.587, 0.114])


def colour_matrix(saturation: jax.Array, hue: jax.Array) -> jax.Array:
    """3x3 RGB map: blend towards luma grey (saturation), then turn about the grey axis by
    `hue` turns: the linear form of HSV jitter."""
    grey = jnp.outer(jnp.ones(3), LUMA)
    saturate = saturation * jnp.eye(3) + (1 - saturation) * grey
    u = jnp.ones(3) / jnp.sqrt(3.0)
    cross = jnp.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    cos, sin = jnp.cos(2 * jnp.pi * hue), jnp.sin(2 * jnp.pi * hue)
    turn = cos * jnp.eye(3) + sin * cross + (1 - cos) * jnp.outer(u, u)
    return turn @ saturate


def mix_colours(x: jax.Array, matrix: jax.Array) -> jax.Array:
    # Three broadcast multiply-adds fuse with their neighbours; an einsum here becomes a
    # 3-column matmul and costs 5x more.
    return sum(x[..., i:i + 1] * matrix[:, i] for i in range(3))


def add_shadow(x: jax.Array, strength: jax.Array, angle: jax.Array, offset: jax.Array) -> jax.Array:
    """Darken the half-plane beyond a random line by `strength`, with a soft edge."""
    h, w = x.shape[:2]
    ys, xs = jnp.meshgrid(jnp.linspace(-0.5, 0.5, h), jnp.linspace(-0.5, 0.5, w), indexing="ij")
    side = jax.nn.sigmoid((xs * jnp.cos(angle) + ys * jnp.sin(angle) - offset) / 0.05)
    return x * (1 - strength * side)[:, :, None, None]
