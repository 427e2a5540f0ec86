"""The observation, action and reward contract of ShirtGraspEnv."""

import numpy as np
import pytest

from vbt_core.contract import ACTION_FIELDS, MAX_DELTA, OBSERVATION_KEYS
from vbt_core.sim import Action, EnvSpec, ShirtGraspEnv, SimConfig

from .conftest import act


def test_observation_shapes_and_dtypes(env):
    obs = env.reset(seed=0)
    assert set(obs) == {"wrist", "overhead", "ee_pos", "gripper_closed"}
    for name in ("wrist", "overhead"):
        assert obs[name].shape == (96, 96, 3) and obs[name].dtype == np.uint8
        assert obs[name].std() > 5, f"{name} camera image is blank"
    assert obs["ee_pos"].shape == (3,) and obs["ee_pos"].dtype == np.float32
    assert obs["gripper_closed"] == 0
    np.testing.assert_allclose(obs["ee_pos"], env.config.start_pos, atol=0.005)


@pytest.mark.parametrize("height, width", [(64, 80), (360, 640)])
def test_resolution_is_configurable_up_to_the_papers(height, width):
    env = ShirtGraspEnv(SimConfig(image_height=height, image_width=width))
    obs = env.reset(seed=1)
    assert obs["wrist"].shape == (height, width, 3) and obs["overhead"].shape == (height, width, 3)
    env.close()


def test_the_env_declares_the_contract_it_follows(env):
    obs = env.reset(seed=0)
    spec = env.spec
    assert set(spec.observation_spec()) == set(obs) == set(OBSERVATION_KEYS)
    for key, declared in spec.observation_spec().items():
        assert np.shape(obs[key]) == declared.shape, key
    assert obs["wrist"].dtype.name == spec.observation_spec()["wrist"].dtype
    spec.check_observation(obs)
    assert list(spec.action_spec()) == list(ACTION_FIELDS)
    assert [spec.action_spec()["dx"].minimum, spec.action_spec()["dx"].maximum] == [-MAX_DELTA, MAX_DELTA]
    with pytest.raises(ValueError, match="obs.overhead"):
        spec.check_observation({**obs, "overhead": obs["overhead"][:, :10]})
    assert EnvSpec.of(env.config.to_dict()) == spec == EnvSpec.from_dict(spec.to_dict())


def test_displacement_is_clipped_to_5cm(env):
    env.reset(seed=0)
    before = env.privileged()["target"]
    _, _, _, _, info = env.step(act(dx=0.2, dy=-0.3))
    after = env.privileged()["target"]
    np.testing.assert_allclose(after - before, [0.05, -0.05, 0.0], atol=1e-9)
    assert info["action_clipped"] and not info["ee_clipped"]
    assert env.last_action == Action(0.05, -0.05, 0.0), "the action as executed"
    _, _, _, _, info = env.step(act(dx=0.01))
    assert not info["action_clipped"]
    np.testing.assert_allclose(env.privileged()["ee_pos"], env.privileged()["target"], atol=0.01)


def test_workspace_box_clips_and_reports(env):
    env.reset(seed=0)
    info = {}
    for _ in range(8):
        _, _, _, _, info = env.step(act(dz=-0.05))
    assert info["ee_clipped"]
    low = np.asarray(env.config.workspace_low)
    assert env.privileged()["target"][2] == pytest.approx(low[2])
    assert env.privileged()["ee_pos"][2] > -0.002, "fingers went through the table"


@pytest.mark.parametrize(
    "bad, field",
    [
        ({"dx": 0, "dy": 0, "dz": 0, "gripper": 0}, "terminate"),
        ({"dx": float("nan"), "dy": 0, "dz": 0, "gripper": 0, "terminate": 0}, "dx"),
        ({"dx": 0, "dy": "up", "dz": 0, "gripper": 0, "terminate": 0}, "dy"),
        ({"dx": 0, "dy": 0, "dz": 0, "gripper": 0.5, "terminate": 0}, "gripper"),
        ({"dx": 0, "dy": 0, "dz": 0, "gripper": 0, "terminate": 2}, "terminate"),
        (np.zeros(4), "shape"),
        ([0, 0, float("inf"), 0, 0], "dz"),
    ],
)
def test_bad_actions_raise_naming_the_field(env, bad, field):
    env.reset(seed=0)
    with pytest.raises(ValueError, match=field):
        env.step(bad)
    assert env.step_count == 0, "a rejected action must not advance the episode"


def test_action_forms_are_equivalent(env):
    env.reset(seed=2)
    a = env.step(Action(dx=0.01, gripper=1))[0]["ee_pos"]
    env.reset(seed=2)
    b = env.step(np.array([0.01, 0, 0, 1, 0]))[0]["ee_pos"]
    np.testing.assert_array_equal(a, b)


def test_truncation_at_100_steps_and_rewards():
    env = ShirtGraspEnv(SimConfig(image_height=16, image_width=16, substeps=1, settle_steps=1))
    env.reset(seed=0)
    for i in range(1, 101):
        _, reward, terminated, truncated, info = env.step(act())
        assert not terminated
        assert truncated == (i == 100)
        assert reward == pytest.approx(-0.01), "no success, so every transition pays -0.01"
    assert info["step"] == 100 and not info["success"]
    with pytest.raises(RuntimeError):
        env.step(act())
    env.close()


def test_terminate_ends_the_episode_without_moving(env):
    env.reset(seed=0)
    before = env.privileged()["ee_pos"]
    _, reward, terminated, truncated, info = env.step(act(dx=0.05, terminate=1))
    assert terminated and not truncated and not info["success"]
    assert reward == pytest.approx(-0.01)
    np.testing.assert_allclose(env.privileged()["ee_pos"], before, atol=1e-6)
