"""Known answers on tiny problems with vector observations (same networks, same updates)."""

from dataclasses import replace

import jax.numpy as jnp
import numpy as np
import pytest

from vbt_core.learn import TrainConfig, train
from vbt_core.learn.losses import batch_advantage_weights
from vbt_core.learn.model import Model

from .conftest import CHAIN_GAMMA, chain_actions, chain_config, chain_states
from .sources import TINY_MLP, Scripted, iql_fixed_point


def test_iql_values_match_the_expectile_fixed_point(chain, chain_models):
    model = chain_models["iql"]
    v_star, q_star = iql_fixed_point(chain, CHAIN_GAMMA, tau=0.9)
    v_mean, _ = iql_fixed_point(chain, CHAIN_GAMMA, tau=0.5)  # SARSA's values, for contrast
    obs = chain_states(chain)
    v = model.v(obs)
    q = np.stack([model.q(obs, chain_actions(chain, dx)) for dx in (-0.05, 0.05)], 1)
    assert np.abs(v - v_star).max() < 0.04, (v, v_star)
    assert np.abs(q - q_star).max() < 0.04, (q, q_star)
    assert np.abs(v - v_mean).max() > 2 * np.abs(v - v_star).max()  # the expectile, not the mean


def test_awac_and_iql_weight_high_advantage_actions_more_than_bc(chain, chain_models):
    """60% of the data step away from the goal: BC's mean follows them, AWAC and IQL do not."""
    obs = chain_states(chain)
    mean_dx = {algo: model.pi(obs)["mean"][:, 0] for algo, model in chain_models.items()}
    assert (mean_dx["bc"] < 0).all(), mean_dx
    for algo in ("awac", "iql"):
        assert (mean_dx[algo] > mean_dx["bc"] + 0.02).all(), mean_dx
        good = chain_models[algo].log_prob(obs, chain_actions(chain, 0.05))
        bad = chain_models[algo].log_prob(obs, chain_actions(chain, -0.05))
        bc_good = chain_models["bc"].log_prob(obs, chain_actions(chain, 0.05))
        bc_bad = chain_models["bc"].log_prob(obs, chain_actions(chain, -0.05))
        assert (good - bad > bc_good - bc_bad).all()


def test_bc_recovers_a_deterministic_scripted_policy(tmp_path):
    data = Scripted()
    config = TrainConfig(algo="bc", steps=1500, batch_size=256, lr=1e-3, net=TINY_MLP, log_every=1500,
                         checkpoint_every=1500)
    model = Model(config, train(config, data.source, tmp_path).params)
    states = np.random.default_rng(1).uniform(-1, 1, (500, 3)).astype(np.float32)
    want, got = Scripted.act(states), model.act({"state": states})
    assert np.abs(got[:, :3] - want[:, :3]).mean() < 0.003  # metres, of steps up to 5 cm
    assert (got[:, 3] == want[:, 3]).mean() > 0.97
    assert (got[:, 4] == want[:, 4]).mean() > 0.97


def test_awac_with_weights_normalised_over_the_batch(chain, chain_models, tmp_path):
    """rlkit's AWAC weighting: softmax(beta * A) over the batch, times its size."""
    advantages = jnp.array([0.0, np.log(2.0) / 10.0, 0.0, -1.0])
    weights = np.asarray(batch_advantage_weights(advantages, beta=10.0))
    assert weights.mean() == pytest.approx(1.0) and weights[1] / weights[0] == pytest.approx(2.0, rel=1e-5)
    config = replace(chain_config("awac", 2000), awac_weights="batch")
    model = Model(config, train(config, chain.source, tmp_path).params)
    obs = chain_states(chain)
    assert (model.pi(obs)["mean"][:, 0] > chain_models["bc"].pi(obs)["mean"][:, 0] + 0.02).all()
    with pytest.raises(ValueError, match="awac_weights"):
        TrainConfig(awac_weights="softmax")
