import numpy as np
import pytest

from vbt_core.learn import AugmentConfig, TrainConfig, train
from vbt_core.learn.model import Model

from .sources import TINY_MLP, Chain

CHAIN_GAMMA = 0.9


def chain_config(algo: str, steps: int) -> TrainConfig:
    """Vector observations through the same networks and updates as images."""
    return TrainConfig(algo=algo, steps=steps, batch_size=256, lr=1e-3, gamma=CHAIN_GAMMA, tau=0.1,
                       net=TINY_MLP, augment=AugmentConfig.off(), log_every=steps, checkpoint_every=steps)


@pytest.fixture(scope="session")
def chain():
    return Chain()


@pytest.fixture(scope="session")
def chain_models(chain, tmp_path_factory):
    """BC, AWAC and IQL trained on the same chain data (40% good actions)."""
    steps = {"bc": 1000, "awac": 2000, "iql": 4000}
    models = {}
    for algo, n in steps.items():
        config = chain_config(algo, n)
        models[algo] = Model(config, train(config, chain.source, tmp_path_factory.mktemp(algo)).params)
    return models


def chain_states(chain) -> dict:
    return {"state": chain.one_hot(range(chain.n - 1))}


def chain_actions(chain, dx: float) -> np.ndarray:
    return np.tile(np.array([[dx, 0, 0, 0, 0]], np.float32), (chain.n - 1, 1))
