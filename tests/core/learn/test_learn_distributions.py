import jax.numpy as jnp
import numpy as np

from vbt_core.learn.distributions import MAX_LOGIT, MixedAction, bound_logits
from vbt_core.learn.keys import new_key


def dist(raw_logits, mean=(0.0, 0.0, 0.0), log_std=(0.0, 0.0, 0.0)):
    raw_logits = jnp.asarray(raw_logits, jnp.float32)
    n = raw_logits.shape[0]
    return MixedAction(jnp.tile(jnp.asarray(mean), (n, 1)), jnp.tile(jnp.asarray(log_std), (n, 1)),
                       bound_logits(raw_logits))


def test_binary_heads_never_give_infinite_log_probs():
    d = dist([[1e30, -1e30], [-1e4, 1e4], [0.0, 0.0], [jnp.inf, -jnp.inf]])
    for flags in ([0, 0], [0, 1], [1, 0], [1, 1]):
        actions = jnp.tile(jnp.asarray([[1.0, -1.0, 0.5, *flags]]), (4, 1))
        log_probs = np.asarray(d.log_prob(actions))
        assert np.isfinite(log_probs).all()
        assert (log_probs > -3 * 0.5 * (1 + 1) - 2 * (MAX_LOGIT + 1)).all()


def test_log_prob_is_the_sum_of_the_gaussian_and_both_bernoullis():
    d = dist([[0.3, -1.2]], mean=(0.1, -0.2, 0.3), log_std=(-1.0, 0.0, 0.5))
    a = jnp.asarray([[0.5, 0.0, -0.4, 1.0, 0.0]])
    std = np.exp([-1.0, 0.0, 0.5])
    z = (np.array([0.5, 0.0, -0.4]) - [0.1, -0.2, 0.3]) / std
    gaussian = np.sum(-0.5 * z**2 - np.log(std) - 0.5 * np.log(2 * np.pi))
    p = 1 / (1 + np.exp(-np.asarray(d.logits[0])))
    assert np.allclose(d.log_prob(a), gaussian + np.log(p[0]) + np.log(1 - p[1]), atol=1e-5)


def test_samples_and_mode_are_valid_actions():
    d = dist([[5.0, -5.0]] * 1000, mean=(0.9, -0.9, 0.0), log_std=(1.0, 1.0, 1.0))
    samples = np.asarray(d.sample(new_key(0)))
    assert samples.shape == (1000, 5)
    assert (np.abs(samples[:, :3]) <= 1).all()
    assert set(np.unique(samples[:, 3:])) <= {0.0, 1.0}
    assert samples[:, 3].mean() > 0.95 and samples[:, 4].mean() < 0.05
    assert np.asarray(d.sample(new_key(0), 7)).shape == (7, 1000, 5)
    assert np.allclose(d.mode()[0], [0.9, -0.9, 0.0, 1.0, 0.0])
