"""One gradient step, shared by the algorithms; an algorithm is just its loss function.

A step is five jitted stages: prepare the batch (layout, scale, normalise; frames not yet at
the network's size are resized here), augment its geometry, its sharpness, its colours, then
`learn`: the gradient of the loss over all parameters, one Adam step, and the target
network's Polyak update (encoder and critic together, agent.py). The stage boundaries are deliberate: XLA's CPU
compiler ignores optimization barriers and, in one program, fused the resize and the
augmentations into the gathers and the layout copies that the convolutions' weight
gradients want, recomputing them many times over (the IQL step took 3-5x longer).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import jax
import optax

from vbt_core.learn.agent import Agent, target_part
from vbt_core.learn.augment import augment, enabled_stages
from vbt_core.learn.config import TrainConfig
from vbt_core.learn.keys import pack, unpack
from vbt_core.learn.preprocess import prepare_batch

# loss(params, target, batch, key, config) -> (loss, metrics)
Loss = Callable[..., tuple[jax.Array, dict]]


@jax.jit
def split_key(data: jax.Array) -> tuple[jax.Array, ...]:
    """Next agent key, augmentation key, loss key (in one jit: eager key ops cost ~10 ms
    each on this CPU)."""
    rng, *keys = jax.random.split(unpack(data), 3)
    return (pack(rng), *keys)


def augment_batch(key: jax.Array, batch: dict, config: TrainConfig) -> dict:
    """Observations and next observations augmented in one pass, each sample and camera of
    either with its own draws (DrQ augments both)."""
    parts = [part for part in ("observations", "next_observations") if part in batch]
    flat = augment(key, {f"{part}/{k}": x for part in parts for k, x in batch[part].items()}, config.augment)
    return {**batch, **{part: {k: flat[f"{part}/{k}"] for k in batch[part]} for part in parts}}


@partial(jax.jit, static_argnames=("config", "loss"))
def learn(agent: Agent, batch: dict, key: jax.Array, config: TrainConfig, loss: Loss) -> tuple[Agent, dict]:
    """The gradient of `loss` over all parameters, one Adam step, the target's Polyak step."""
    grads, metrics = jax.grad(loss, has_aux=True)(agent.params, agent.target, batch, key, config)
    state = agent.state.apply_gradients(grads=grads)
    target = agent.target
    if target is not None:
        target = optax.incremental_update(target_part(state.params), target, config.tau)
    return agent.replace(state=state, target=target), metrics


@dataclass(frozen=True)
class Update:
    """update(agent, batch, config) -> (agent, metrics): pure, like jaxrl's, in five jits."""

    loss: Loss
    reads_next: bool = True  # BC never looks at next observations: they are not prepared

    def __call__(self, agent: Agent, batch: dict, config: TrainConfig) -> tuple[Agent, dict]:
        # The key chain never waits for `learn`, so dispatching the next batch's stages
        # never waits for this step's gradient.
        rng, aug_key, loss_key = split_key(agent.rng)
        batch = augment_batch(aug_key, self.prepare(batch, config), config)
        agent, metrics = learn(agent, batch, loss_key, config, self.loss)
        return agent.replace(rng=rng), metrics

    def prepare(self, batch: dict, config: TrainConfig) -> dict:
        if not self.reads_next:
            batch = {k: v for k, v in batch.items() if k != "next_observations"}
        return prepare_batch(batch, config.network.image_size)

    def compiled_flops(self, agent: Agent, batch: dict, config: TrainConfig) -> float:
        """XLA's cost-analysis FLOPs of one step, summed over the compiled stages."""

        def flops(jitted, *args, **static):
            cost = jitted.lower(*args, **static).compile().cost_analysis()
            return float((cost[0] if isinstance(cost, list) else cost).get("flops", 0.0))

        rng, aug_key, loss_key = split_key(agent.rng)
        raw = {k: v for k, v in batch.items() if self.reads_next or k != "next_observations"}
        total = flops(prepare_batch, raw, image_size=config.network.image_size)
        prepared = self.prepare(batch, config)
        frames = {f"{part}/{k}": x for part in ("observations", "next_observations") if part in prepared
                  for k, x in prepared[part].items() if x.ndim == 5}
        for stage in enabled_stages(config.augment) if frames else ():
            total += flops(stage, aug_key, frames, config=config.augment)
        batch = augment_batch(aug_key, prepared, config)
        return total + flops(learn, agent, batch, loss_key, config=config, loss=self.loss)
