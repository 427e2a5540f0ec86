"""Training configuration: frozen, typed dataclasses (CleanRL style), hashable so a config can
be a static argument of the jitted updates.

Advantage weights (AWAC, IQL) use the *multiplier* convention, as the IQL paper defines its
inverse temperature: w = min(exp(beta * (Q - V)), max_weight). The VBT paper says "inverse
temperature 0.1"; read as a multiplier that gives weights within exp(+-0.1) of 1 for our
rewards (-0.01 a step, +1 on success: |Q - V| stays well under 1), which is behaviour cloning
under another name. We read 0.1 as the temperature that AWAC's code (rlkit) divides the
advantage by, exp(A / 0.1), i.e. beta = 10: IQL's own value for sparse 0/1 success rewards
(AntMaze). `beta` is a setting; beta=0.1 gives the literal multiplier reading.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace

from vbt_core.learn.algorithms import ALGORITHMS

STEMS = ("conv", "patch")


@dataclass(frozen=True)
class NetConfig:
    """One architecture for policy, Q and V: per-camera ResNet, then an MLP."""

    image_size: int = 32  # square side the stored frames are resized to
    channels: tuple[int, ...] = (16, 32, 32)  # one stride-2 conv per stage
    blocks: tuple[int, ...] = (0, 0, 1)  # residual blocks after each stage's conv; an int: all stages
    feature_dim: int = 64  # per-camera features after the projection
    hidden_dims: tuple[int, ...] = (256, 256)
    # The first stage's stride-2 layer: "conv", ResNet's 3x3 convolution, or "patch", 2x2
    # patches through one linear map (ConvNeXt's patchify stem, at patch size 2).
    stem: str = "conv"

    def __post_init__(self) -> None:
        if isinstance(self.blocks, int):
            object.__setattr__(self, "blocks", (self.blocks,) * len(self.channels))
        if not 8 <= self.image_size <= 512:
            raise ValueError(f"net.image_size: allowed 8..512, got {self.image_size}")
        if not self.channels or min(self.channels) < 1:
            raise ValueError(f"net.channels: need at least one stage of >= 1 channel, got {self.channels}")
        if self.image_size < 2 ** len(self.channels):
            raise ValueError("net.image_size: too small for one stride-2 conv per stage")
        if len(self.blocks) != len(self.channels) or min(self.blocks) < 0:
            raise ValueError(f"net.blocks: one count >= 0 per stage of channels {self.channels}, got {self.blocks}")
        if self.feature_dim < 1 or not self.hidden_dims:
            raise ValueError("net: feature_dim >= 1 and at least one hidden layer")
        if self.stem not in STEMS:
            raise ValueError(f"net.stem: expected one of {STEMS}, got {self.stem!r}")
        if self.stem == "patch" and self.image_size % 2:
            raise ValueError(f"net.image_size: the patch stem needs an even size, got {self.image_size}")


PRESETS = {
    # Sized with bench/train.py on the 2-core CPU (README.md): 32 = 96 / 3, an exact area
    # resize; 48x48 halved the IQL rate, a residual block costs little only at the last stage.
    # The patch stem: XLA's CPU weight gradient of the 3x3 first conv was a third of the
    # whole IQL gradient step; as a matmul it costs a fifth of that.
    "small": NetConfig(stem="patch"),
    # The paper gives no sizes: ResNet-18 widths and depth at the stored 96x96, for a GPU.
    "paper": NetConfig(image_size=96, channels=(64, 128, 256, 512), blocks=(2, 2, 2, 2), feature_dim=256),
}


@dataclass(frozen=True)
class AugmentConfig:
    """Strength of each image augmentation; 0 turns that one off (`AugmentConfig.off()`)."""

    brightness: float = 0.1  # max |delta| added to [0, 1] pixels
    contrast: float = 0.3  # factor drawn in [1 - c, 1 + c]
    saturation: float = 0.3  # factor drawn in [1 - s, 1 + s]
    hue: float = 0.03  # max |hue shift|, in turns of the colour wheel
    sharpness: float = 0.5  # blend drawn in [1 - s, 1 + s]: < 1 blurs, > 1 sharpens
    shadow: float = 0.4  # max darkening of a random half-plane
    rotation: float = 5.0  # max |angle|, degrees
    crop: float = 0.08  # max shift of a pad-and-crop, as a fraction of the image side

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if value < 0:
                raise ValueError(f"augment.{f.name}: expected >= 0 (0 turns it off), got {value}")
        if self.shadow > 1 or self.crop >= 0.5:
            raise ValueError("augment: shadow allowed 0..1, crop allowed 0..0.5")

    @classmethod
    def off(cls) -> "AugmentConfig":
        return cls(**{f.name: 0 for f in fields(cls)})


# Changing these between runs on one workdir does not change what is learned.
RESUMABLE_FIELDS = ("steps", "log_every", "checkpoint_every", "keep_checkpoints")


WEIGHTINGS = ("clipped", "batch")
ENCODERS = ("shared", "separate")


def setting(default, help: str, choices: tuple | None = None):
    """A config field with its documentation (what `vbt train --help` shows) and, where only
    some values are allowed, those (the config checks them)."""
    return field(default=default, metadata={"help": help, "choices": choices})


@dataclass(frozen=True)
class TrainConfig:
    algo: str = setting("iql", "the learning algorithm", choices=tuple(ALGORITHMS))
    preset: str = setting("small", "network size (NetConfig presets)", choices=tuple(PRESETS))
    steps: int = setting(10_000, "gradient steps to train for (a run resumes up to it)")
    seed: int = setting(0, "seeds the parameters, the data sampling and the augmentations")
    batch_size: int = setting(64, "transitions per gradient step")
    lr: float = setting(3e-4, "Adam's learning rate")
    gamma: float = setting(0.99, "discount")
    tau: float = setting(0.005, "rate of the target network's (encoder and critic) soft update")
    expectile: float = setting(0.9, "IQL's expectile for V")
    beta: float = setting(10.0, "inverse temperature, multiplies the advantage (config.py's docstring)")
    max_weight: float = setting(100.0, "advantage weights are clipped here")
    awac_samples: int = setting(4, "actions drawn from pi to estimate V = E_pi Q in AWAC")
    awac_weights: str = setting("clipped", "AWAC's advantage weights: 'clipped', exp(beta A) clipped at "
                                "max_weight (as IQL's), or 'batch', the softmax of beta A over the batch "
                                "times its size (rlkit's AWAC default)", choices=WEIGHTINGS)
    encoders: str = setting("shared", "'shared': one image encoder for pi, Q and V, trained by Q's loss "
                            "(DrQ's; fast); 'separate': pi and V each with an encoder of their own, "
                            "trained by their own losses (the paper's architecture; vbt bench train "
                            "gives its cost)", choices=ENCODERS)
    augment: AugmentConfig = field(default_factory=AugmentConfig, metadata={"help": "image augmentation strengths"})
    net: NetConfig | None = setting(None, "the network; None: the preset's")
    log_every: int = setting(100, "steps between metric records")
    checkpoint_every: int = setting(1000, "steps between checkpoints")
    keep_checkpoints: int = setting(2, "checkpoints kept on disk, the newest")

    def __post_init__(self) -> None:
        for f in fields(self):
            choices, value = f.metadata.get("choices"), getattr(self, f.name)
            if choices is not None and value not in choices:
                raise ValueError(f"{f.name}: expected one of {choices}, got {value!r}")
        for name in ("steps", "batch_size", "awac_samples", "log_every", "checkpoint_every",
                     "keep_checkpoints"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}: expected >= 1, got {getattr(self, name)}")
        for name, low, high in (("gamma", 0, 1), ("tau", 0, 1), ("expectile", 0, 1)):
            if not low < getattr(self, name) <= high:
                raise ValueError(f"{name}: allowed ({low}, {high}], got {getattr(self, name)}")
        if self.lr <= 0 or self.beta < 0 or self.max_weight <= 0:
            raise ValueError("lr > 0, beta >= 0 and max_weight > 0 are required")

    @property
    def network(self) -> NetConfig:
        return self.net or PRESETS[self.preset]

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "TrainConfig":
        data = dict(data)
        data["augment"] = AugmentConfig(**data.get("augment", {}))
        if data.get("net") is not None:  # JSON has lists where NetConfig has tuples
            data["net"] = NetConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in data["net"].items()})
        return cls(**data)

    def learning_part(self) -> "TrainConfig":
        """This config with the fields that may differ on resume set to their defaults."""
        return replace(self, **{name: getattr(TrainConfig, name) for name in RESUMABLE_FIELDS})
