"""Grasping is by contact and friction: on the shirt it lifts, 5 cm beside it misses."""

import numpy as np
import pytest

from vbt_core.protocols.scripted import FOOTPRINT, ScriptedOperator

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


SEEDS = range(2, 10)


def scripted_pinch(env, seed, on_shirt):
    """The scripted operator's pinch: aimed at the shirt with its approach noise (1.2 cm), or at
    its deliberate near miss; returns the aim point and the last info."""
    env.reset(seed=seed)
    operator = ScriptedOperator(seed)
    point, info = operator.aim(env, on_shirt), {}
    for action in operator.pinch(env, point, lift=0.35):
        info = env.step(action)[4]
    return point, info


def test_noisy_scripted_grasps_lift_the_shirt(env):
    lifted = [scripted_pinch(env, seed, on_shirt=True)[1]["success"] for seed in SEEDS]
    assert sum(lifted) >= 7, f"lifted on {sum(lifted)} of {len(lifted)} seeds: {lifted}"


def test_near_misses_keep_the_open_footprint_clear_and_miss(env):
    missed = []
    for seed in SEEDS:
        env.reset(seed=seed)
        vertices = env.privileged()["shirt_vertices"][:, :2]
        point, info = scripted_pinch(env, seed, on_shirt=False)
        outside = np.maximum(np.abs(vertices - point[:2]) - FOOTPRINT, 0)
        assert np.linalg.norm(outside, axis=1).min() >= 0.0099, f"seed {seed}: the footprint is not 1 cm clear"
        missed.append(info["lift_fraction"] == 0.0 and not info["grasped"])
    assert sum(missed) >= 7, f"missed on {sum(missed)} of {len(missed)} seeds: {missed}"


def test_the_final_transition_of_a_success_pays_plus_one(env):
    env.reset(seed=0)
    rewards = []
    for action in ScriptedOperator(0).actions("success", env):
        _, reward, terminated, truncated, info = env.step(action)
        rewards.append(reward)
        if terminated or truncated:
            break
    assert terminated and info["success"]
    assert rewards[-1] == pytest.approx(1.0)
    assert rewards[:-1] == pytest.approx([-0.01] * (len(rewards) - 1)), "success is paid once, at the end"
