"""Offline RL from images: BC, AWAC and IQL in JAX/Flax (the paper's "Learning algorithms").

    from vbt_core.learn import TrainConfig, train, load_model, PolicyActor
    train(TrainConfig(algo="iql", steps=10_000), source, "runs/iql-0", on_metrics=print)
    model = load_model("runs/iql-0"); model.q(obs, actions); model.v(obs); model.act(obs)

`source` is any DataSource (source.py): `sample(batch_size, rng)` and `__len__`.
"""

from vbt_core.learn.algorithms import ALGORITHMS
from vbt_core.learn.config import PRESETS, AugmentConfig, NetConfig, TrainConfig
from vbt_core.learn.model import Model, load_model
from vbt_core.learn.policy import PolicyActor
from vbt_core.learn.source import Batch, DataSource
from vbt_core.learn.train import read_metrics, train

__all__ = [
    "ALGORITHMS", "PRESETS", "AugmentConfig", "Batch", "DataSource", "Model", "NetConfig", "PolicyActor",
    "TrainConfig", "load_model", "read_metrics", "train",
]
