"""What `vbt reproduce` runs: the paper's four datasets, equal in training steps, its grid of
learners on them, and the sizes of each scale.

The paper (Sec. V) compares Success, Coverage+Success, LfP (play)+Success and VBT datasets of
equal size, the mixtures 50/50 by steps, and trains BC only where every episode ends in
success (Success, VBT); AWAC and IQL on all four. Every dataset holds out a share of its
episodes (Fig. 6 reads train against held-out Q); VBT holds out more, because its held-out
episodes are the key-step set of Figs. 4 and 5 (the paper's had 35)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace

# Dataset kind -> mixture by share of steps. Names are store dataset names' suffixes.
DATASETS: dict[str, dict[str, float]] = {
    "success": {"success": 1.0},
    "coverage-success": {"coverage": 0.5, "success": 0.5},
    "play-success": {"play": 0.5, "success": 0.5},
    "vbt": {"vbt": 1.0},
}
LABELS = {"success": "Success", "coverage-success": "Coverage+Success", "play-success": "Play+Success",
          "vbt": "VBT"}

# (dataset kind, algorithm): the paper's Table 1.
GRID: tuple[tuple[str, str], ...] = (
    ("success", "bc"), ("success", "awac"), ("success", "iql"),
    ("coverage-success", "awac"), ("coverage-success", "iql"),
    ("play-success", "awac"), ("play-success", "iql"),
    ("vbt", "bc"), ("vbt", "awac"), ("vbt", "iql"),
)
# The models Table 1's claims compare (vbt_core.study.claims): they get a scale's `claim_seeds`,
# since a difference of two models' rates is only as sure as the seeds behind each.
CLAIM_MODELS: frozenset[tuple[str, str]] = frozenset({("vbt", "iql"), ("vbt", "bc"), ("success", "bc"),
                                                     ("success", "iql")})


def grid_of(models: Sequence[str] = ()) -> tuple[tuple[str, str], ...]:
    """The runs of GRID named "dataset/algo" in `models` (none named: all of it), for a study
    of some models only, such as trying a lever on the ones whose claims did not hold."""
    names = {f"{kind}/{algo}" for kind, algo in GRID}
    unknown = [m for m in models if m not in names]
    if unknown:
        raise ValueError(f"models: {unknown} are not in the paper's grid; allowed: {', '.join(sorted(names))}")
    return tuple(run for run in GRID if not models or f"{run[0]}/{run[1]}" in models)


def kinds_of(grid: Sequence[tuple[str, str]]) -> tuple[str, ...]:
    """The datasets a grid trains on, and always VBT's: its held-out episodes are Fig. 5's."""
    return tuple(kind for kind in DATASETS if kind == "vbt" or any(k == kind for k, _ in grid))


@dataclass(frozen=True)
class Scale:
    name: str
    train_steps_per_dataset: int  # steps each dataset trains on (equal across datasets)
    grad_steps: int  # gradient steps per model
    seeds: int  # training seeds of a model no Table-1 claim compares
    rollouts_per_seed: int  # A/B rollouts of each trained model (one seed's checkpoint)
    claim_seeds: int | None = None  # training seeds of each of CLAIM_MODELS (None: `seeds`)
    heldout: float = 0.1  # share of each dataset's episodes held out
    vbt_heldout: float = 0.25  # share of the VBT dataset's held out (the key-step episodes)
    preset: str = "small"  # network preset (vbt_core.learn.config.PRESETS)
    image_size: int = 96  # camera side at collection (the network resizes to its own)

    def seeds_of(self, kind: str, algo: str) -> int:
        return (self.claim_seeds or self.seeds) if (kind, algo) in CLAIM_MODELS else self.seeds

    def with_seeds(self, seeds: int) -> Scale:
        """Every model with `seeds` seeds (`vbt reproduce --seeds`): a lever run on one seed."""
        return replace(self, seeds=seeds, claim_seeds=None)

    def total_steps(self, kind: str) -> int:
        """The dataset's size before its hold-out, so that its train split is the same size
        for every kind."""
        share = self.vbt_heldout if kind == "vbt" else self.heldout
        return round(self.train_steps_per_dataset / (1.0 - share))

    def holdout(self, kind: str) -> float:
        return self.vbt_heldout if kind == "vbt" else self.heldout

    def steps_needed(self, kinds: Sequence[str] = tuple(DATASETS)) -> dict[str, int]:
        """Usable steps each protocol must have stored for the datasets of `kinds` to be drawn."""
        need: dict[str, int] = {}
        for kind, mix in ((k, DATASETS[k]) for k in kinds):
            for protocol, share in mix.items():
                need[protocol] = max(need.get(protocol, 0), round(share * self.total_steps(kind)))
        return need

    def to_dict(self) -> dict:
        return asdict(self)


SCALES: dict[str, Scale] = {
    # The whole pipeline at toy sizes: what the test suite runs end to end.
    "smoke": Scale("smoke", train_steps_per_dataset=240, grad_steps=20, seeds=1, rollouts_per_seed=2,
                   heldout=0.2, vbt_heldout=0.4),
    # 4 seeds of each model a Table-1 claim compares and 2 of the others (28 runs), 20 A/B
    # rollouts each, in under 120 minutes on 2 CPU cores (issue 26). At 10,000 gradient steps a
    # run, training alone would take 97 minutes at the quietest 2-core rate measured (21.5 grad
    # steps/s a process) and 138 at 2026-12-19's (15); 6,000 fits. Fixed before the run.
    "small": Scale("small", train_steps_per_dataset=4000, grad_steps=6_000, seeds=2, claim_seeds=4,
                   rollouts_per_seed=20),
    # The paper's sizes (10,000-step datasets, 700,000 gradient steps), for a GPU.
    "paper": Scale("paper", train_steps_per_dataset=10_000, grad_steps=700_000, seeds=3, rollouts_per_seed=34,
                   preset="paper"),
}
