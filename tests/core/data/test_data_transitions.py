"""Frame stacking by index, the fixed batch format, rewards and masks."""

from __future__ import annotations

import numpy as np
import pytest

from vbt_core.data import EpisodeArrays, TransitionDataset, episode_rewards, stack_indices
from vbt_core.data.transitions import returns_to_go, rewards_and_masks
from vbt_core.data.codec import decode_physics, decode_png, encode_physics, encode_png


def make_episode(episode_id: int, num_steps: int, terminated: bool = True, size: int = 8) -> EpisodeArrays:
    """Frame t of episode e is filled with 10 * e + t, so a batch shows where it came from."""
    values = 10 * episode_id + np.arange(num_steps + 1)
    image = np.broadcast_to(values[:, None, None, None], (num_steps + 1, size, size, 3)).astype(np.uint8)
    ends = np.zeros(num_steps, bool)
    ends[-1] = True
    return EpisodeArrays(
        episode_id=episode_id, wrist=image, overhead=255 - image,
        ee_pos=np.stack([values, values, values], 1).astype(np.float32),
        gripper_closed=(np.arange(num_steps + 1) % 2).astype(np.float32),
        actions=np.tile(np.float32([0.01, 0, 0, 1, 0]), (num_steps, 1)),
        terminated=ends & terminated, truncated=ends & (not terminated))


def test_stacking_repeats_the_first_frame_at_episode_start():
    np.testing.assert_array_equal(stack_indices(4, offset=10), [
        [10, 10, 10, 10], [10, 10, 10, 11], [10, 10, 11, 12], [10, 11, 12, 13], [11, 12, 13, 14]])


def test_batches_have_the_fixed_format_and_stack_within_episodes():
    data = TransitionDataset([make_episode(1, 5), make_episode(2, 3, terminated=False)],
                             {1: True, 2: False})
    assert len(data) == 8 and data.num_observations == 6 + 4  # each frame held once
    batch = data.batch(np.array([5, 0]))  # episode 2 step 0, episode 1 step 0
    obs, nxt = batch["observations"], batch["next_observations"]
    assert obs["wrist"].shape == (2, 4, 8, 8, 3) and obs["wrist"].dtype == np.uint8
    assert obs["overhead"].shape == (2, 4, 8, 8, 3)
    assert obs["ee_pos"].shape == (2, 4, 3) and obs["ee_pos"].dtype == np.float32
    assert obs["gripper_closed"].shape == (2, 4) and obs["gripper_closed"].dtype == np.float32
    assert batch["actions"].shape == (2, 5) and batch["actions"].dtype == np.float32
    for key in ("rewards", "masks"):
        assert batch[key].shape == (2,) and batch[key].dtype == np.float32
    assert obs["wrist"][:, :, 0, 0, 0].tolist() == [[20, 20, 20, 20], [10, 10, 10, 10]]
    assert nxt["wrist"][:, :, 0, 0, 0].tolist() == [[20, 20, 20, 21], [10, 10, 10, 11]]
    assert obs["gripper_closed"][0].tolist() == [0, 0, 0, 0]
    assert nxt["overhead"][1, :, 0, 0, 0].tolist() == [245, 245, 245, 244]


def test_rewards_and_masks_come_from_labels_and_termination():
    data = TransitionDataset([make_episode(1, 5), make_episode(2, 3, terminated=False)],
                             {1: True, 2: True})
    first, second = data.episode(1), data.episode(2)
    np.testing.assert_allclose(first["rewards"], [-0.01] * 4 + [1.0])
    assert first["masks"].tolist() == [1, 1, 1, 1, 0]
    np.testing.assert_allclose(second["rewards"], [-0.01, -0.01, 1.0])
    assert second["masks"].tolist() == [1, 1, 0]  # truncated at the limit: over, the label paid, no bootstrap
    assert second["next_observations"]["wrist"][:, -1, 0, 0, 0].tolist() == [21, 22, 23]
    np.testing.assert_allclose(episode_rewards(3, False), [-0.01] * 3)


def test_sampling_is_seeded_and_covers_the_dataset():
    data = TransitionDataset([make_episode(i, 4) for i in range(1, 4)], {i: False for i in range(1, 4)})
    a = data.sample(256, np.random.default_rng(7))
    b = data.sample(256, np.random.default_rng(7))
    np.testing.assert_array_equal(a["observations"]["wrist"], b["observations"]["wrist"])
    assert not np.array_equal(data.sample(256, np.random.default_rng(8))["observations"]["wrist"], a["observations"]["wrist"])
    frames = {10 * e + t for e in (1, 2, 3) for t in range(4)}  # every o_t of every episode
    assert set(a["observations"]["wrist"][:, -1, 0, 0, 0].tolist()) == frames
    with pytest.raises(ValueError, match="batch_size"):
        data.sample(0, np.random.default_rng(0))


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="success"):
        TransitionDataset([make_episode(1, 3)], {})
    with pytest.raises(KeyError, match="episode_id"):
        TransitionDataset([make_episode(1, 3)], {1: True}).episode(9)
    good = make_episode(1, 3)
    with pytest.raises(ValueError, match="wrist"):
        EpisodeArrays(1, good.wrist[:-1], good.overhead, good.ee_pos, good.gripper_closed,
                      good.actions, good.terminated, good.truncated)


def test_codecs_are_lossless():
    image = np.random.default_rng(0).integers(0, 256, (12, 20, 3), dtype=np.uint8)
    np.testing.assert_array_equal(decode_png(encode_png(image)), image)
    state = np.random.default_rng(1).normal(size=100)
    np.testing.assert_array_equal(decode_physics(encode_physics(state)), state)
    with pytest.raises(ValueError, match="frame"):
        encode_png(image.astype(np.float32))


def test_returns_to_go_discount_the_rewards_that_follow_and_stop_at_a_terminal_mask():
    rewards, masks = rewards_and_masks(np.array([False, False, True]), success=True)
    assert np.allclose(returns_to_go(rewards, masks, 0.5), [-0.01 + 0.5 * (-0.01 + 0.5 * 1.0), -0.01 + 0.5, 1.0])
    # A mask of 0 mid-array starts a new return: what follows is not bootstrapped into it.
    assert np.allclose(returns_to_go(np.array([1.0, 2.0, 3.0]), np.array([1.0, 0.0, 0.0]), 0.9), [1.0 + 1.8, 2.0, 3.0])
