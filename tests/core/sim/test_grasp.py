"""Grasping is by contact and friction: on the shirt it lifts, 5 cm beside it misses."""

import numpy as np

from .conftest import pinch_and_lift


def test_grasp_on_the_shirt_lifts_it_to_success(env):
    for seed in (0, 1):
        env.reset(seed=seed)
        centre = env.privileged()["shirt_vertices"].mean(axis=0)
        info = pinch_and_lift(env, centre)
        assert info["grasped"], f"seed {seed}: shirt not held between the fingers"
        assert info["success"] and info["lift_fraction"] > 0.8, f"seed {seed}: {info}"


def test_grasp_5cm_beside_the_shirt_misses(env):
    env.reset(seed=0)
    vertices = env.privileged()["shirt_vertices"]
    centre = vertices.mean(axis=0)
    beside = np.array([centre[0], vertices[:, 1].max() + 0.05])
    info = pinch_and_lift(env, beside)
    assert not info["grasped"] and not info["success"]
    assert info["lift_fraction"] < 0.05
