"""The success classifier learns what the final frames show, measured out of fold; labels
that images do not explain give chance accuracy; a saved model predicts what it did."""

import numpy as np
import pytest

from vbt_core.learn.success_model import SuccessConfig, calibration, cross_fit, from_bytes, predict, to_bytes


def frames(n: int, seed: int) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Noise; a success's overhead frame holds a bright 8 x 8 square somewhere."""
    rng = np.random.default_rng(seed)
    labels = rng.random(n) < 0.5
    images = {camera: rng.integers(0, 120, (n, 32, 32, 3), dtype=np.uint8) for camera in ("overhead", "wrist")}
    for i in np.flatnonzero(labels):
        y, x = rng.integers(0, 24, 2)
        images["overhead"][i, y:y + 8, x:x + 8] = 250
    return images, labels


CONFIG = SuccessConfig(steps=150)


def test_out_of_fold_accuracy_follows_what_the_frames_show():
    images, labels = frames(96, 0)
    fit = cross_fit(images, labels, CONFIG)
    assert sorted(set(fit.fold)) == [0, 1] and len(fit.out_of_fold) == 96
    assert ((fit.out_of_fold > 0.5) == labels).mean() >= 0.9
    shuffled = np.random.default_rng(1).permutation(labels)  # labels the frames do not explain
    unexplained = cross_fit(images, shuffled, CONFIG)
    assert ((unexplained.out_of_fold > 0.5) == shuffled).mean() < 0.75

    config, params = from_bytes(to_bytes(fit))
    assert config == CONFIG
    more, more_labels = frames(32, 2)
    p = predict(params, more, config)
    assert np.allclose(p, predict(fit.params, more, CONFIG), atol=1e-6)
    assert ((p > 0.5) == more_labels).mean() >= 0.9


def test_bad_labels_and_configs_are_refused():
    images, _ = frames(8, 0)
    with pytest.raises(ValueError, match="both successes and failures"):
        cross_fit(images, np.ones(8, bool), CONFIG)
    with pytest.raises(ValueError, match="folds"):
        SuccessConfig(folds=1)


def test_calibration_bins_hold_every_prediction_once():
    p, outcome = np.array([0.05, 0.1, 0.5, 0.55, 0.95, 1.0]), np.array([0, 0, 1, 0, 1, 1], bool)
    bins = calibration(p, outcome)
    assert [(b["low"], b["n"], b["observed"]) for b in bins] == [(0.0, 2, 0.0), (0.4, 2, 0.5), (0.8, 2, 1.0)]
    assert sum(b["n"] for b in bins) == len(p)
