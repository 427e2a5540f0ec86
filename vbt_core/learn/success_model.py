"""A success classifier on an episode's final frames (every camera's last observation), to
triage labels: votes go first where it is least sure, and a decided majority it confidently
contradicts is flagged for review. The policies' encoder family (encoders.py) with one
logit on top, trained by binary cross-entropy on decided majority labels.

Its accuracy is measured out of fold: the labelled episodes are split into `folds` parts,
each part predicted by models trained on the others, so every labelled episode has a
prediction from models that never saw its label (and a wrong majority in the training set
cannot be memorised into agreeing with itself). Each fold averages `members` models of
different seeds, trained on mirrored samples as well: one model's held-out accuracy moved
2-3 points with its seed (docs/measurements.md). Unlabelled episodes get every model's mean.

With `prune` (confident learning), the folds are fitted twice: the second fit leaves out of
training the majorities the first one contradicts with the confidence that flags them for
review (vbt_core/data/flags.py), so a few wrong votes do not move many predictions. Every
label is still predicted out of fold, the left-out ones included.

    fit = cross_fit({"wrist": (N, H, W, 3) uint8, ...}, labels, SuccessConfig())
    fit.out_of_fold        # (N,) P(success) of each labelled episode
    predict(fit.params, frames_of_others, fit.config)
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from functools import partial

import flax.linen as nn
import flax.serialization
import jax
import jax.numpy as jnp
import numpy as np
import optax

from vbt_core.data.flags import model_contradicts
from vbt_core.learn.augment import augment
from vbt_core.learn.config import AugmentConfig, NetConfig
from vbt_core.learn.encoders import ObservationEncoder
from vbt_core.learn.networks import MLP
from vbt_core.learn.preprocess import resize_frames


@dataclass(frozen=True)
class SuccessConfig:
    net: NetConfig = field(default_factory=lambda: NetConfig(image_size=32, feature_dim=32, hidden_dims=(64,)))
    augment: AugmentConfig = field(default_factory=lambda: AugmentConfig(saturation=0.0, hue=0.0, sharpness=0.0,
                                                                         shadow=0.0))
    steps: int = 300
    batch_size: int = 64
    learning_rate: float = 1e-3
    folds: int = 2
    members: int = 5  # models per fold, of different seeds, averaged
    # Each training sample mirrored left-right at random, every camera alike: a mirrored
    # scene succeeds as the scene does (a policy's actions would not mirror with it).
    mirror: bool = True
    # A second fit without the labels the first contradicts confidently (module docstring).
    prune: bool = True
    seed: int = 0

    def __post_init__(self) -> None:
        if self.steps < 1 or self.batch_size < 1 or self.members < 1 or self.learning_rate <= 0:
            raise ValueError("success model: steps, batch_size and members >= 1, learning_rate > 0")
        if self.folds < 2:
            raise ValueError(f"success model: folds >= 2 (each label predicted by models that never saw it), got {self.folds}")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict) -> SuccessConfig:
        values = dict(values)
        net = {k: tuple(v) if isinstance(v, list) else v for k, v in values.pop("net", {}).items()}
        return cls(net=NetConfig(**net), augment=AugmentConfig(**values.pop("augment", {})), **values)


class SuccessClassifier(nn.Module):
    """{camera: prepared frames (B, s, s, 1, 3)} -> (B,) logits of P(success)."""

    net: NetConfig

    @nn.compact
    def __call__(self, frames: dict[str, jax.Array]) -> jax.Array:
        features = MLP(self.net.hidden_dims)(ObservationEncoder(self.net)(frames))
        return nn.Dense(1)(features)[:, 0]


@dataclass
class SuccessFit:
    config: SuccessConfig
    params: list  # members parameter trees per fold, fold by fold
    out_of_fold: np.ndarray  # (N,) P(success) of each labelled episode, from the fold that left it out
    fold: np.ndarray  # (N,) which fold each labelled episode was held out in
    left_out: np.ndarray  # (N,) bool: labels the final models did not train on (prune)


def _prepare(frames: dict[str, np.ndarray], size: int) -> dict[str, jax.Array]:
    """{camera: (N, H, W, 3) uint8} -> {camera: (N, size, size, 1, 3) float in [0, 1]}."""
    return {camera: resize_frames(jnp.asarray(x)[:, None], size) for camera, x in sorted(frames.items())}


@jax.jit
def mirror(key: jax.Array, frames: dict[str, jax.Array]) -> dict[str, jax.Array]:
    """Each sample's frames (B, s, s, T, 3) flipped left-right with probability 1/2, every
    camera of a sample alike."""
    flip = jax.random.bernoulli(key, 0.5, (len(next(iter(frames.values()))),))[:, None, None, None, None]
    return {camera: jnp.where(flip, x[:, :, ::-1], x) for camera, x in frames.items()}


def _optimiser(learning_rate: float) -> optax.GradientTransformation:
    return optax.adamw(learning_rate, weight_decay=1e-4)


@partial(jax.jit, static_argnames=("net", "learning_rate"))
def _update(params, state, batch: dict[str, jax.Array], y: jax.Array, net: NetConfig, learning_rate: float):
    """One gradient step of binary cross-entropy; compiled once for every fold and member."""
    def loss_fn(p):
        return optax.sigmoid_binary_cross_entropy(SuccessClassifier(net).apply(p, batch), y).mean()

    grads = jax.grad(loss_fn)(params)
    updates, state = _optimiser(learning_rate).update(grads, state, params)
    return optax.apply_updates(params, updates), state


def _train_one(prepared: dict[str, jax.Array], labels: np.ndarray, config: SuccessConfig, fold: int, member: int):
    """One model on `prepared`'s samples; its draws depend on (config.seed, fold, member) alone."""
    stream = fold * config.members + member
    key, init_key = jax.random.split(jax.random.fold_in(jax.random.key(config.seed), stream))
    params = SuccessClassifier(config.net).init(init_key, {c: x[:1] for c, x in prepared.items()})
    state = _optimiser(config.learning_rate).init(params)
    targets = jnp.asarray(labels, jnp.float32)
    n = len(labels)
    rng = np.random.default_rng((config.seed, stream))
    for _ in range(config.steps):
        index = rng.integers(0, n, min(config.batch_size, n))
        key, augment_key, mirror_key = jax.random.split(key, 3)
        batch = augment(augment_key, {c: x[index] for c, x in prepared.items()}, config.augment)
        if config.mirror:
            batch = mirror(mirror_key, batch)
        params, state = _update(params, state, batch, targets[index], config.net, config.learning_rate)
    return params


@partial(jax.jit, static_argnames="net")
def _probabilities(params, prepared: dict[str, jax.Array], net: NetConfig) -> jax.Array:
    return jax.nn.sigmoid(SuccessClassifier(net).apply(params, prepared))


def _fit_folds(prepared: dict[str, jax.Array], labels: np.ndarray, fold: np.ndarray, trusted: np.ndarray,
               config: SuccessConfig) -> tuple[list, np.ndarray]:
    """Each fold's `members` models, trained on the other folds' trusted labels; their mean
    predicts the fold. Returns (params fold by fold, out-of-fold P(success))."""
    out_of_fold, params = np.zeros(len(labels)), []
    for k in range(config.folds):
        train, held_out = (fold != k) & trusted, fold == k
        training = {c: x[train] for c, x in prepared.items()}
        members = [_train_one(training, labels[train], config, k, m) for m in range(config.members)]
        params.extend(members)
        held = {c: x[held_out] for c, x in prepared.items()}
        out_of_fold[held_out] = np.mean([np.asarray(_probabilities(p, held, config.net)) for p in members], axis=0)
    return params, out_of_fold


def cross_fit(frames: dict[str, np.ndarray], labels: np.ndarray, config: SuccessConfig) -> SuccessFit:
    """Train `members` models per fold on the other folds' labels (with `prune`, twice: the
    second time without those the first contradicts); every label is predicted out of fold."""
    labels = np.asarray(labels, bool)
    n = len(labels)
    if n < 2 * config.folds or labels.all() or not labels.any():
        raise ValueError(f"labels: need at least {2 * config.folds} decided episodes with both successes and "
                         f"failures, got {n} ({int(labels.sum())} successes)")
    prepared = _prepare(frames, config.net.image_size)
    fold = np.random.default_rng(config.seed).permutation(n) % config.folds
    params, out_of_fold = _fit_folds(prepared, labels, fold, np.ones(n, bool), config)
    left_out = np.zeros(n, bool)
    doubted = model_contradicts(out_of_fold, labels) if config.prune else left_out
    # Fit again only if there is something to leave out and every fold keeps labels to learn from.
    if doubted.any() and all((fold != k)[~doubted].any() for k in range(config.folds)):
        left_out = doubted
        params, out_of_fold = _fit_folds(prepared, labels, fold, ~left_out, config)
    return SuccessFit(config, params, out_of_fold, fold, left_out)


def predict(params: list, frames: dict[str, np.ndarray], config: SuccessConfig, batch: int = 256) -> np.ndarray:
    """(N,) P(success): the mean of every fold's models."""
    n = len(next(iter(frames.values())))
    out = np.zeros(n)
    for start in range(0, n, batch):
        prepared = _prepare({c: x[start:start + batch] for c, x in frames.items()}, config.net.image_size)
        out[start:start + batch] = np.mean([np.asarray(_probabilities(p, prepared, config.net)) for p in params], axis=0)
    return out


def to_bytes(fit: SuccessFit) -> bytes:
    """Every model's parameters and the config, in one file (flax msgpack)."""
    return flax.serialization.msgpack_serialize({"config": json.dumps(fit.config.to_dict()),
                                                 "params": {str(i): p for i, p in enumerate(fit.params)}})


def from_bytes(data: bytes) -> tuple[SuccessConfig, list]:
    stored = flax.serialization.msgpack_restore(data)
    return SuccessConfig.from_dict(json.loads(stored["config"])), [stored["params"][k] for k in sorted(stored["params"], key=int)]


def calibration(p: np.ndarray, outcome: np.ndarray, bins: int = 5) -> list[dict]:
    """A reliability line: for each equal-width bin of predicted P(success) holding episodes,
    the mean prediction against the share that succeeded."""
    p, outcome = np.asarray(p, float), np.asarray(outcome, bool)
    which = np.minimum((p * bins).astype(int), bins - 1)
    return [{"low": b / bins, "high": (b + 1) / bins, "n": int((which == b).sum()),
             "predicted": float(p[which == b].mean()), "observed": float(outcome[which == b].mean())}
            for b in range(bins) if (which == b).any()]
