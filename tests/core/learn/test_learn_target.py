"""The target network: the encoder and the critic Polyak-averaged together, the only
encoder that the targets read; and the one loss that trains the online encoder (issue 12,
item 1.2)."""

from importlib import import_module

import jax
import numpy as np
import pytest

from vbt_core.learn import AugmentConfig, TrainConfig, iql
from vbt_core.learn.agent import create_agent, target_part
from vbt_core.learn.algorithms import ALGORITHMS
from vbt_core.learn.losses import critic_loss
from vbt_core.learn.model import Model
from vbt_core.learn.networks import Networks
from vbt_core.learn.source import observation_spec

from .sources import TINY_IMAGES, TableSource

TAU = 0.3  # large, so that a few steps move the target visibly


def image_source(n: int = 16, seed: int = 0) -> TableSource:
    """Random frames at the networks' size, with ee_pos beside them."""
    rng = np.random.default_rng(seed)
    size = TINY_IMAGES.image_size

    def obs():
        return {"wrist": rng.integers(0, 256, (n, 4, size, size, 3), np.uint8),
                "ee_pos": rng.uniform(0.2, 0.6, (n, 4, 3)).astype(np.float32)}

    actions = np.concatenate([rng.uniform(-0.05, 0.05, (n, 3)), rng.integers(0, 2, (n, 2))], 1)
    return TableSource(obs(), actions.astype(np.float32), rng.uniform(-1, 1, n).astype(np.float32),
                       np.ones(n, np.float32), obs())


def setup(algo: str):
    config = TrainConfig(algo=algo, batch_size=8, tau=TAU, net=TINY_IMAGES, augment=AugmentConfig.off())
    source = image_source()
    return config.learning_part(), source, create_agent(config, observation_spec(source.batch(np.arange(1))["observations"]))


def perturbed(params: dict, seed: int) -> dict:
    leaves, tree = jax.tree.flatten(params)
    keys = jax.random.split(jax.random.key(seed), len(leaves))
    return jax.tree.unflatten(tree, [x + 0.5 * jax.random.normal(k, x.shape) for x, k in zip(leaves, keys)])


@pytest.mark.parametrize("algo", ["iql", "awac"])
def test_the_target_network_is_the_polyak_average_of_encoder_and_critic(algo):
    config, source, agent = setup(algo)
    assert set(agent.target) == {"encoder", "critic"}
    update, rng = ALGORITHMS[algo].update, np.random.default_rng(0)
    expected = target_part(agent.params)
    for _ in range(3):
        agent, _ = update(agent, source.sample(8, rng), config)
        expected = jax.tree.map(lambda p, t: TAU * p + (1 - TAU) * t, target_part(agent.params), expected)
    for got, want in zip(jax.tree.leaves(agent.target), jax.tree.leaves(expected)):
        assert np.allclose(got, want, rtol=1e-5, atol=1e-6)
    online, target = jax.tree.leaves(agent.params["encoder"]), jax.tree.leaves(agent.target["encoder"])
    assert not all(np.allclose(a, b) for a, b in zip(online, target)), "the target encoder lags the online one"


def test_bc_has_no_target_network():
    _, _, agent = setup("bc")
    assert agent.target is None


def test_iqls_targets_are_the_target_q_and_v_of_the_next_state_through_the_online_encoder():
    """target Q(s, a) = min of the target network's twins (target encoder and critic);
    the TD target r + gamma * mask * V(s') with V(s') through the online encoder, which V
    is trained on (the pixel IQL reference)."""
    config, source, agent = setup("iql")
    batch = ALGORITHMS["iql"].update.prepare(source.batch(np.arange(8)), config)
    params, target, nets = agent.params, agent.target, Networks.of(config.network)
    target = {**target, "encoder": perturbed(target["encoder"], 2)}  # so that the two encoders differ
    target_q, td_target = jax.jit(iql.targets, static_argnames="config")(params, target, batch, None, config)
    want_q = nets.critic.apply(target["critic"], nets.encoder.apply(target["encoder"], batch["observations"]),
                               batch["actions"]).min(0)
    next_v = nets.value.apply(params["value"], nets.encoder.apply(params["encoder"], batch["next_observations"]))
    want_td = batch["rewards"] + config.gamma * batch["masks"] * next_v
    assert np.allclose(target_q, want_q, rtol=1e-5, atol=1e-6)
    assert np.allclose(td_target, want_td, rtol=1e-5, atol=1e-6)
    through_target = nets.value.apply(params["value"], nets.encoder.apply(target["encoder"], batch["next_observations"]))
    assert not np.allclose(td_target, batch["rewards"] + config.gamma * batch["masks"] * through_target)


def test_awacs_targets_read_the_target_encoder_not_the_online_one():
    algo = "awac"
    config, source, agent = setup(algo)
    targets = jax.jit(import_module(f"vbt_core.learn.{algo}").targets, static_argnames="config")
    batch = ALGORITHMS[algo].update.prepare(source.batch(np.arange(8)), config)
    params, target, key = agent.params, agent.target, jax.random.key(0)
    want = targets(params, target, batch, key, config)
    moved_online = {**params, "encoder": perturbed(params["encoder"], 1)}
    for got, expected in zip(jax.tree.leaves(targets(moved_online, target, batch, key, config)),
                             jax.tree.leaves(want)):
        assert np.array_equal(got, expected)
    moved_target = {**target, "encoder": perturbed(target["encoder"], 1)}
    for got, expected in zip(jax.tree.leaves(targets(params, moved_target, batch, key, config)),
                             jax.tree.leaves(want)):
        assert not np.allclose(got, expected)


def test_only_qs_td_loss_trains_iqls_encoder():
    """V and pi read the online encoder through stop_gradient (learn/README.md says why)."""
    config, source, agent = setup("iql")
    batch = ALGORITHMS["iql"].update.prepare(source.batch(np.arange(8)), config)
    params, target, key, nets = agent.params, agent.target, jax.random.key(0), Networks.of(config.network)
    _, td_target = iql.targets(params, target, batch, key, config)

    def q_loss(encoder):
        features = nets.encoder.apply(encoder, batch["observations"])
        return critic_loss(nets, params["critic"], features, batch["actions"], td_target)[0]

    grads = jax.jit(jax.grad(iql.loss, has_aux=True), static_argnames="config")(params, target, batch, key, config)[0]
    for got, want in zip(jax.tree.leaves(grads["encoder"]), jax.tree.leaves(jax.jit(jax.grad(q_loss))(params["encoder"]))):
        assert np.allclose(got, want, rtol=1e-4, atol=1e-6)


def test_separate_encoders_give_pi_and_v_their_own_trained_by_their_own_losses():
    """encoders="separate" (the paper's architecture): IQL's pi and V each read an encoder of
    their own, which their losses train; Q's loss trains Q's encoder alone. AWAC gets one for
    pi; BC, with one network, none."""
    config = TrainConfig(algo="iql", batch_size=8, tau=TAU, net=TINY_IMAGES, augment=AugmentConfig.off(),
                         encoders="separate").learning_part()
    source = image_source()
    spec = observation_spec(source.batch(np.arange(1))["observations"])
    agent = create_agent(config, spec)
    assert set(agent.params) == {"encoder", "actor", "critic", "value", "actor_encoder", "value_encoder"}
    assert set(agent.target) == {"encoder", "critic"}
    for algo, extra in (("awac", {"actor_encoder"}), ("bc", set())):
        other = create_agent(TrainConfig(algo=algo, net=TINY_IMAGES, encoders="separate").learning_part(), spec)
        assert set(other.params) == {"encoder", "actor", *(["critic"] if algo == "awac" else [])} | extra
    batch = ALGORITHMS["iql"].update.prepare(source.batch(np.arange(8)), config)
    grads = jax.jit(jax.grad(iql.loss, has_aux=True), static_argnames="config")(
        agent.params, agent.target, batch, jax.random.key(0), config)[0]
    for name in ("encoder", "actor_encoder", "value_encoder"):
        assert any(np.abs(g).max() > 0 for g in jax.tree.leaves(grads[name])), f"{name} is trained"
    # Q's encoder gets the gradient of Q's TD loss alone.
    nets = Networks.of(config.network)
    _, td_target = iql.targets(agent.params, agent.target, batch, None, config)

    def q_loss(encoder):
        features = nets.encoder.apply(encoder, batch["observations"])
        return critic_loss(nets, agent.params["critic"], features, batch["actions"], td_target)[0]

    for got, want in zip(jax.tree.leaves(grads["encoder"]), jax.tree.leaves(jax.jit(jax.grad(q_loss))(agent.params["encoder"]))):
        assert np.allclose(got, want, rtol=1e-4, atol=1e-6)
    # A model reads each head's own encoder: V moves with V's encoder, Q does not.
    raw = source.batch(np.arange(8))
    model = Model(config, agent.params, target=agent.target)
    moved = Model(config, {**agent.params, "value_encoder": perturbed(agent.params["value_encoder"], 3)},
                  target=agent.target)
    assert not np.allclose(model.v(raw["observations"]), moved.v(raw["observations"]))
    assert np.array_equal(model.q(raw["observations"], raw["actions"]), moved.q(raw["observations"], raw["actions"]))
