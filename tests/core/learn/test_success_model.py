"""The success classifier learns what the final frames show, measured out of fold by the
mean of each fold's models; labels that images do not explain give chance accuracy; a saved
model predicts what it did; mirroring flips a sample's cameras together; wrong labels the
first fit is sure of are left out of the final models' training."""

import dataclasses

import jax
import numpy as np
import pytest

from vbt_core.learn.success_model import (SuccessConfig, calibration, cross_fit, from_bytes, mirror, predict,
                                          to_bytes)


def frames(n: int, seed: int) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Noise; a success's overhead frame holds a bright 8 x 8 square somewhere."""
    rng = np.random.default_rng(seed)
    labels = rng.random(n) < 0.5
    images = {camera: rng.integers(0, 120, (n, 32, 32, 3), dtype=np.uint8) for camera in ("overhead", "wrist")}
    for i in np.flatnonzero(labels):
        y, x = rng.integers(0, 24, 2)
        images["overhead"][i, y:y + 8, x:x + 8] = 250
    return images, labels


CONFIG = SuccessConfig(steps=150, members=2)


def test_out_of_fold_accuracy_follows_what_the_frames_show():
    images, labels = frames(96, 0)
    fit = cross_fit(images, labels, CONFIG)
    assert sorted(set(fit.fold)) == [0, 1] and len(fit.out_of_fold) == 96
    assert ((fit.out_of_fold > 0.5) == labels).mean() >= 0.9
    assert len(fit.params) == CONFIG.folds * CONFIG.members
    for k in range(CONFIG.folds):  # each held-out episode: the mean of its own fold's models, none other
        held_out = {camera: x[fit.fold == k] for camera, x in images.items()}
        own = fit.params[k * CONFIG.members:(k + 1) * CONFIG.members]
        assert np.allclose(predict(own, held_out, CONFIG), fit.out_of_fold[fit.fold == k], rtol=0, atol=1e-7)
        assert not np.allclose(predict(own[:1], held_out, CONFIG), fit.out_of_fold[fit.fold == k], rtol=0, atol=1e-7)
    shuffled = np.random.default_rng(1).permutation(labels)  # labels the frames do not explain
    unexplained = cross_fit(images, shuffled, dataclasses.replace(CONFIG, members=1))
    assert ((unexplained.out_of_fold > 0.5) == shuffled).mean() < 0.75

    config, params = from_bytes(to_bytes(fit))
    assert config == CONFIG
    more, more_labels = frames(32, 2)
    p = predict(params, more, config)
    assert np.allclose(p, predict(fit.params, more, CONFIG), atol=1e-6)
    assert ((p > 0.5) == more_labels).mean() >= 0.9


def test_labels_the_first_fit_confidently_contradicts_are_left_out_of_training():
    images, truth = frames(96, 0)
    wrong = np.array([3, 17, 40, 71])
    labels = truth.copy()
    labels[wrong] = ~labels[wrong]
    pruned, kept = (cross_fit(images, labels, dataclasses.replace(CONFIG, prune=p)) for p in (True, False))
    assert set(np.flatnonzero(pruned.left_out)) == set(wrong.tolist())
    assert not kept.left_out.any()
    # the first fit is the unpruned one; the final models trained without the wrong labels
    first = kept.out_of_fold
    assert (np.where(labels, 1 - first, first)[wrong] >= 0.9).all()
    assert not any(np.allclose(a["params"]["Dense_0"]["kernel"], b["params"]["Dense_0"]["kernel"])
                   for a, b in zip(pruned.params, kept.params))
    assert ((pruned.out_of_fold[wrong] > 0.5) == truth[wrong]).all()  # still predicted, out of fold
    clean = cross_fit(images, truth, CONFIG)  # nothing contradicted: one fit, as without pruning
    assert not clean.left_out.any()
    assert np.array_equal(clean.out_of_fold, cross_fit(images, truth, dataclasses.replace(CONFIG, prune=False)).out_of_fold)


def test_bad_labels_and_configs_are_refused():
    images, _ = frames(8, 0)
    with pytest.raises(ValueError, match="both successes and failures"):
        cross_fit(images, np.ones(8, bool), CONFIG)
    with pytest.raises(ValueError, match="folds"):
        SuccessConfig(folds=1)
    with pytest.raises(ValueError, match="members"):
        SuccessConfig(members=0)


def test_mirror_flips_each_sample_left_right_every_camera_alike():
    rng = np.random.default_rng(0)
    frames = {camera: rng.random((64, 8, 8, 1, 3)).astype(np.float32) for camera in ("overhead", "wrist")}
    out = mirror(jax.random.key(0), frames)
    flipped = {}
    for camera, x in frames.items():
        y = np.asarray(out[camera])
        mirrored = np.array([np.array_equal(y[i], x[i, :, ::-1]) for i in range(64)])
        kept = np.array([np.array_equal(y[i], x[i]) for i in range(64)])
        assert (mirrored | kept).all()  # each sample as it was, or mirrored left-right
        flipped[camera] = mirrored
    assert np.array_equal(flipped["overhead"], flipped["wrist"]) and 16 < flipped["wrist"].sum() < 48


def test_mirroring_changes_what_is_learned():
    images, labels = frames(16, 3)  # the same draws either way: only the flips differ
    on, off = (cross_fit(images, labels, dataclasses.replace(CONFIG, steps=3, members=1, mirror=m)).out_of_fold
               for m in (True, False))
    assert not np.allclose(on, off, rtol=0, atol=1e-7)


def test_calibration_bins_hold_every_prediction_once():
    p, outcome = np.array([0.05, 0.1, 0.5, 0.55, 0.95, 1.0]), np.array([0, 0, 1, 0, 1, 1], bool)
    bins = calibration(p, outcome)
    assert [(b["low"], b["n"], b["observed"]) for b in bins] == [(0.0, 2, 0.0), (0.4, 2, 0.5), (0.8, 2, 1.0)]
    assert sum(b["n"] for b in bins) == len(p)
