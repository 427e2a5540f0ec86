import dataclasses

import dm_pix as pix
import jax.numpy as jnp
import numpy as np
import pytest
from PIL import Image, ImageEnhance, ImageFilter

from vbt_core.data import EpisodeArrays, TransitionDataset
from vbt_core.learn.augment import augment, blur, colour_affine, colour_matrix, mix_colours, warp
from vbt_core.learn.config import AugmentConfig
from vbt_core.learn.keys import new_key
from vbt_core.learn.preprocess import prepare_observations, resize_frames
from vbt_core.learn.source import at_image_size


def frames(batch=6, size=16, same_frames=True, seed=0):
    """Prepared frames (B, H, W, T, 3) with a smooth random image per sample."""
    rng = np.random.default_rng(seed)
    image = rng.uniform(0.2, 0.8, (1, size, size, 1, 3)).astype(np.float32)
    x = np.repeat(np.repeat(image, batch, 0), 4, 3)
    if not same_frames:
        x = x + rng.uniform(-0.1, 0.1, x.shape).astype(np.float32)
    return jnp.asarray(x)


def obs(**kw):
    return {"wrist": frames(**kw), "overhead": frames(seed=1, **kw),
            "ee_pos": jnp.ones((6, 4, 3)), "gripper_closed": jnp.zeros((6, 4))}


def only(name):
    return dataclasses.replace(AugmentConfig.off(), **{name: getattr(AugmentConfig(), name)})


def test_keeps_shape_dtype_and_range_and_passes_vectors_through():
    o = obs(same_frames=False)
    out = augment(new_key(0), o, AugmentConfig())
    for key in o:
        assert out[key].shape == o[key].shape and out[key].dtype == o[key].dtype
    assert float(out["wrist"].min()) >= 0 and float(out["wrist"].max()) <= 1
    assert out["ee_pos"] is o["ee_pos"] and out["gripper_closed"] is o["gripper_closed"]


def test_one_draw_per_sample_shared_by_its_four_frames():
    """Identical frames stay identical within a sample, identical samples come out different."""
    out = np.asarray(augment(new_key(3), obs(), AugmentConfig())["wrist"])
    assert np.allclose(out, out[:, :, :, :1], atol=1e-6)
    differences = [np.abs(out[i] - out[j]).max() for i in range(6) for j in range(i)]
    assert min(differences) > 1e-3


def test_cameras_and_keys_draw_independently():
    o = {"a": frames(), "b": frames()}
    out = augment(new_key(0), o, AugmentConfig())
    assert np.abs(np.asarray(out["a"]) - np.asarray(out["b"])).max() > 1e-3
    again = augment(new_key(0), o, AugmentConfig())
    assert np.array_equal(out["a"], again["a"])  # same key, same draws


@pytest.mark.parametrize("name", [f.name for f in dataclasses.fields(AugmentConfig)])
def test_each_augmentation_changes_the_image_alone_and_can_be_turned_off(name):
    o = obs(same_frames=False)
    changed = augment(new_key(1), o, only(name))["wrist"]
    assert np.abs(np.asarray(changed) - np.asarray(o["wrist"])).max() > 1e-3
    everything_but = dataclasses.replace(AugmentConfig(), **{name: 0})
    assert not np.array_equal(augment(new_key(1), o, everything_but)["wrist"],
                              augment(new_key(1), o, AugmentConfig())["wrist"]), f"{name}: 0 did not turn it off"
    assert np.array_equal(augment(new_key(1), o, AugmentConfig.off())["wrist"], o["wrist"])


def test_rotation_matches_dm_pix():
    x = frames(batch=1, same_frames=False)[0]
    h, w, t, c = x.shape
    ours = warp(x, jnp.float32(0.1), jnp.zeros(2))
    theirs = pix.rotate(x.reshape(h, w, t * c), jnp.float32(0.1), order=1, mode="nearest").reshape(x.shape)
    assert np.abs(np.asarray(ours) - np.asarray(theirs)).max() < 1e-5


def test_colour_affine_is_dm_pix_brightness_then_contrast_then_the_colour_matrix():
    v = jnp.asarray(np.random.default_rng(2).uniform(0, 1, (12, 10, 4, 3)), jnp.float32)
    matrix = colour_matrix(jnp.float32(1.2), jnp.float32(0.02))
    contrasted = pix.adjust_contrast(pix.adjust_brightness(v, 0.07).reshape(12, 10, 12), 1.3).reshape(v.shape)
    affine, offset = colour_affine(v.mean(axis=(0, 1)), 0.07, 1.3, matrix)
    assert np.allclose(mix_colours(v, affine) + offset, mix_colours(contrasted, matrix), atol=1e-5)


@pytest.mark.parametrize("factor", [0.7, 1.3])
def test_saturation_is_pil_colour_enhance(factor):
    """PIL's ImageEnhance.Color blends with its own luma grey (ITU-R 601: 299, 587, 114)."""
    image = np.random.default_rng(3).integers(0, 256, (8, 9, 3), np.uint8)
    theirs = np.asarray(ImageEnhance.Color(Image.fromarray(image)).enhance(factor), np.float32)
    ours = np.asarray(mix_colours(jnp.asarray(image, jnp.float32), colour_matrix(jnp.float32(factor), 0.0)))
    assert np.abs(np.clip(ours, 0, 255) - theirs).max() <= 1.5  # PIL rounds its grey and its result


def test_hue_turns_about_the_grey_axis():
    identity, full_turn = colour_matrix(1.0, 0.0), colour_matrix(1.0, 1.0)
    assert np.allclose(identity, np.eye(3), atol=1e-6) and np.allclose(full_turn, np.eye(3), atol=1e-5)
    third = np.asarray(colour_matrix(1.0, 1 / 3))
    assert np.allclose(third @ [1, 0, 0], [0, 1, 0], atol=1e-5)  # a third of a turn: red to green
    assert np.allclose(third @ [0.4, 0.4, 0.4], [0.4, 0.4, 0.4], atol=1e-6)  # greys stay grey
    turned = np.asarray(colour_matrix(1.0, 0.1)) @ [0.9, 0.2, 0.1]
    assert turned.sum() == pytest.approx(1.2, abs=1e-5)  # the grey level is kept


def test_crop_is_an_integer_shift_with_edges_repeated():
    x = frames(batch=1, same_frames=False)[0]
    shifted = np.asarray(warp(x, jnp.float32(0.0), jnp.array([2.0, -1.0])))
    assert np.allclose(shifted[2:, :-1], np.asarray(x)[:-2, 1:], atol=1e-6)
    assert np.allclose(shifted[0], shifted[1], atol=1e-6)  # the top row repeated


def test_sharpness_blurs_like_pil_smooth():
    image = np.random.default_rng(0).integers(0, 256, (8, 9, 3), np.uint8)
    theirs = np.asarray(Image.fromarray(image).filter(ImageFilter.SMOOTH), np.float32)
    ours = np.asarray(blur(jnp.asarray(image, jnp.float32)[:, :, None, :]))[:, :, 0]
    assert np.abs(ours - theirs)[1:-1, 1:-1].max() <= 0.5  # PIL rounds; its border is left as is
    assert np.allclose(blur(jnp.full((8, 5, 4, 3), 0.3)), 0.3, atol=1e-6)  # edges renormalised


def test_resize_is_a_rounded_area_average_in_the_prepared_layout():
    stored = np.random.default_rng(0).integers(0, 256, (2, 4, 96, 96, 3), np.uint8)
    out = np.asarray(resize_frames(jnp.asarray(stored), 32))
    assert out.shape == (2, 32, 32, 4, 3) and out.dtype == np.float32
    want = np.round(stored.reshape(2, 4, 32, 3, 32, 3, 3).mean(axis=(3, 5))).transpose(0, 2, 3, 1, 4) / 255
    assert np.allclose(out, want, atol=1e-6)
    assert resize_frames(jnp.asarray(stored[:, :, :90, :90]), 32).shape == (2, 32, 32, 4, 3)  # any size
    prepared = prepare_observations({"wrist": stored, "ee_pos": np.ones((2, 4, 3))}, 32)
    assert prepared["ee_pos"].dtype == jnp.float32


@pytest.mark.parametrize("stored_size", [96, 90])
def test_a_dataset_downsampled_once_prepares_as_its_stored_frames_do(stored_size):
    """Training downsamples a dataset's frames once; inference resizes each observation: the
    networks must see the same pixels either way."""
    rng = np.random.default_rng(1)
    episodes = [EpisodeArrays(i, *rng.integers(0, 256, (2, 6, stored_size, stored_size, 3), np.uint8),
                              np.zeros((6, 3), np.float32), np.zeros(6, np.float32), np.zeros((5, 5), np.float32),
                              np.zeros(5, bool), np.zeros(5, bool)) for i in (1, 2)]
    data = TransitionDataset(episodes, {1: True, 2: False})
    small = at_image_size(data, 32, chunk=5)  # chunks that do not divide the 12 frames
    assert small.nbytes < data.nbytes and data.batch(np.arange(3))["observations"]["wrist"].shape[2] == stored_size
    for part in ("observations", "next_observations"):
        stored, downsampled = data.batch(np.arange(10))[part], small.batch(np.arange(10))[part]
        assert downsampled["wrist"].shape == (10, 4, 32, 32, 3)
        for key in ("wrist", "overhead"):
            assert np.array_equal(prepare_observations(stored, 32)[key], prepare_observations(downsampled, 32)[key])


