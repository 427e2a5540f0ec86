"""The claim rules: every claim is a 95% bootstrap interval over seeds first (then rollouts or
episodes), read as holds (clear of 0 the paper's way), does not hold (clear of 0 the other
way) or undetermined (spanning 0); and the scales keep the datasets' train splits equal."""

from __future__ import annotations

import numpy as np
import pytest

from vbt_core.study import SCALES
from vbt_core.study.claims import RATE_CLAIMS, best_claim, gap_claim, overfit_claim, paper_claims, power_line, rate_claim
from vbt_core.study.intervals import distance_draws, fixed_rng, seeds_needed, verdict
from vbt_core.study.plan import CLAIM_MODELS, DATASETS, GRID, grid_of, kinds_of


def row(*seeds: tuple[int, int]) -> dict:
    """A Table 1 row from its seeds' (successes, rollouts), pooled as app/services/reproduce.py pools them."""
    k, n = sum(s[0] for s in seeds), sum(s[1] for s in seeds)
    return {"successes": k, "rollouts": n, "rate": k / n,
            "seeds": [{"seed": i, "successes": s[0], "rollouts": s[1]} for i, s in enumerate(seeds)]}


@pytest.mark.parametrize("better, worse, found", [
    ([(28, 30), (2, 30)], [(15, 30), (15, 30)], "undetermined"),  # equal rates, one model's seeds far apart
    ([(30, 30), (10, 30)], [(12, 30), (12, 30)], "undetermined"),  # +27 points pooled, but one seed is the worse
    ([(27, 30)] * 4, [(12, 30)] * 4, "holds"),
    ([(12, 30)] * 4, [(27, 30)] * 4, "does not hold"),
    ([(2, 2)], [(0, 2)], "undetermined"),  # +100 points of 2 rollouts each, one seed each
])
def test_a_rate_difference_is_read_off_its_interval_over_seeds_and_rollouts(better, worse, found):
    claim = rate_claim({"vbt/iql": row(*better), "success/bc": row(*worse)}, "vbt/iql", "success/bc", "paper")
    assert claim["verdict"] == found, claim["measured"]
    assert claim["holds"] is (found == "holds")
    assert claim["claim"] == "VBT IQL succeeds more often than Success BC"


def test_a_clear_gaps_interval_holds_the_true_difference_and_two_of_two_is_not_a_result():
    clear = rate_claim({"vbt/iql": row(*[(27, 30)] * 4), "success/bc": row(*[(12, 30)] * 4)},
                       "vbt/iql", "success/bc", "paper")
    low, high = clear["interval"]
    assert low < 0.5 < high and high - low < 0.3
    assert clear["measured"].startswith("90% (108/120) against 40% (48/120): +50 points "
                                        "(95% interval over seeds and rollouts: [")
    tiny = rate_claim({"vbt/iql": row((2, 2)), "success/bc": row((0, 2))}, "vbt/iql", "success/bc", "paper")
    assert tiny["interval"] == pytest.approx([-0.11, 0.92], abs=0.02)  # Beta(3, 1) - Beta(1, 3)


def test_the_probability_of_improvement_compares_seeds():
    above, below = row((27, 30), (26, 30), (28, 30), (25, 30)), row((12, 30), (13, 30), (11, 30), (14, 30))
    table = {"vbt/iql": above, "success/bc": below}
    assert rate_claim(table, "vbt/iql", "success/bc", "p")["measured"].endswith("improvement over seeds 1.00")
    assert rate_claim(table, "success/bc", "vbt/iql", "p")["measured"].endswith("improvement over seeds 0.00")


@pytest.mark.parametrize("others, found", [
    ({"vbt/bc": [(18, 30)] * 4, "success/iql": [(15, 30)] * 4}, "holds"),
    ({"vbt/bc": [(18, 30)] * 4, "success/iql": [(30, 30), (30, 30), (6, 30), (6, 30)]}, "undetermined"),  # wide
    ({"vbt/bc": [(29, 30)] * 4, "success/iql": [(15, 30)] * 4}, "does not hold"),
])
def test_the_best_model_beats_the_highest_of_every_other_model_replicate_by_replicate(others, found):
    table = {"vbt/iql": row(*[(24, 30)] * 4), **{model: row(*seeds) for model, seeds in others.items()}}
    claim = best_claim(table, "vbt/iql", "paper")
    assert claim["verdict"] == found, claim["measured"]
    assert claim["holds"] is (found == "holds")


def gaps(per_seed: list[list[float]]) -> dict:
    """results["key_steps"] for one model with the given per-seed, per-episode Q - V at the missed grasp."""
    mean = float(np.mean(per_seed)) if np.size(per_seed) else None
    return {"models": {"vbt/iql": {"missed_grasp": {"gap": {"mean": mean, "se": None, "n": len(per_seed[0])}}}},
            "per_seed": {"vbt/iql": {"missed_grasp": per_seed}}}


def noisy(mean: float, n: int = 20, sd: float = 0.01) -> list[float]:
    return list(mean + sd * np.random.default_rng(int(mean * 1000) % 97).standard_normal(n))


@pytest.mark.parametrize("per_seed, found", [
    ([noisy(-0.10), noisy(-0.08), noisy(-0.12)], "holds"),
    ([noisy(+0.10), noisy(+0.08)], "does not hold"),
    ([noisy(-0.30), noisy(+0.10)], "undetermined"),  # the seeds disagree in sign (the mean is -0.1)
    ([[-1.0, 0.8] * 5], "undetermined"),  # one seed, its episodes far apart (the mean is -0.1)
])
def test_a_value_gap_holds_when_its_interval_over_seeds_and_episodes_is_below_zero(per_seed, found):
    claim = gap_claim(gaps(per_seed), "vbt/iql", "missed_grasp", "p")
    assert claim["verdict"] == found, claim["measured"]
    assert claim["holds"] is (found == "holds")
    low, high = claim["interval"]
    assert low <= np.mean(per_seed) <= high


def test_a_value_gap_of_one_episode_is_undetermined():
    too_few = gap_claim(gaps([[-1.0], [-0.9]]), "vbt/iql", "missed_grasp", "p")
    assert too_few["verdict"] == "undetermined" and too_few["interval"] is None
    assert too_few["measured"] == "too few held-out episodes (1)"


def spread(w1: float) -> list[float]:
    return list(w1 + 0.01 * np.random.default_rng(int(w1 * 100)).standard_normal(1000))


def test_overfitting_compares_train_to_held_out_distances_by_their_replicates():
    hist = {model: {"w1": w1, "w1_draws": spread(w1)}
            for model, w1 in (("coverage-success/iql", 0.2), ("vbt/iql", 0.05), ("vbt/awac", 0.21))}
    assert overfit_claim(hist, "coverage-success/iql", "vbt/iql", "p")["verdict"] == "holds"
    assert overfit_claim(hist, "vbt/iql", "coverage-success/iql", "p")["verdict"] == "does not hold"
    close = overfit_claim(hist, "coverage-success/iql", "vbt/awac", "p")
    assert close["verdict"] == "undetermined" and close["interval"][0] < -0.01 < close["interval"][1]


def test_distance_replicates_resample_whole_episodes_of_each_split():
    train, heldout = [np.zeros(1), np.zeros(3)], [np.ones(2)]
    lengths = distance_draws(train, heldout, lambda t, h: len(t) + 10 * len(h), fixed_rng(), reps=200)
    assert set(lengths) == {22, 24, 26}, "2, 4 or 6 train steps: whole episodes drawn, the held-out one each time"


def test_a_verdict_reads_an_interval_of_what_the_paper_says_is_positive():
    assert [verdict(0.01, 0.2), verdict(-0.2, -0.01), verdict(-0.1, 0.1)] == ["holds", "does not hold", "undetermined"]


def test_seeds_needed_and_the_power_line():
    assert seeds_needed(0.1, 0.1) == 16  # 2 * 0.01 * 2.8^2 / 0.01 = 15.68
    assert seeds_needed(0.2, 0.13) == 38  # 2 * 0.04 * 7.84 / 0.0169 = 37.1
    table = {"vbt/iql": row((24, 30), (18, 30)), "success/bc": row((21, 30), (15, 30)), "vbt/bc": row((20, 30),)}
    line = power_line(table)  # each two-seed model's seed variance is 0.02: sd 0.141 over 2 models
    assert "standard deviation of 14 points (pooled over 2 models)" in line
    assert line.endswith("needs 19 seeds per model, and this study has 1 of each model Table 1's claims compare: "
                         "too few.")  # 18.56 rounded up
    table["vbt/bc"] = row((20, 30), (20, 30))
    table["play-success/iql"] = row((20, 30),)  # a model no claim compares: its one seed is not the count
    assert "this study has 2 of each model" in power_line(table)
    assert "no model has two seeds" in power_line({"vbt/iql": row((24, 30))})


def test_small_trains_four_seeds_of_each_model_table_1_compares_and_two_of_the_others():
    compared = {model for better, worse, _ in RATE_CLAIMS for model in (better, worse)}
    assert {f"{kind}/{algo}" for kind, algo in CLAIM_MODELS} == compared
    small = SCALES["small"]
    seeds = {f"{kind}/{algo}": small.seeds_of(kind, algo) for kind, algo in GRID}
    assert seeds == {model: 4 if model in compared else 2 for model in seeds}
    assert sum(seeds.values()) == 28
    assert {small.with_seeds(1).seeds_of(kind, algo) for kind, algo in GRID} == {1}  # --seeds: every model


@pytest.mark.parametrize("scale", list(SCALES.values()), ids=list(SCALES))
def test_every_dataset_trains_on_the_scales_steps_and_needs_are_covered(scale):
    for kind in DATASETS:
        assert scale.total_steps(kind) * (1 - scale.holdout(kind)) == pytest.approx(scale.train_steps_per_dataset, abs=1)
    needed = scale.steps_needed()
    assert needed["success"] == scale.total_steps("success")  # the most any dataset draws of it
    assert needed["coverage"] == round(0.5 * scale.total_steps("coverage-success"))


def test_a_study_of_some_models_checks_only_the_claims_about_them():
    assert grid_of(("vbt/iql",)) == (("vbt", "iql"),) and len(grid_of()) == len(GRID)
    with pytest.raises(ValueError, match="models: \\['vbt/dance'\\]"):
        grid_of(("vbt/dance",))
    assert kinds_of(grid_of(("success/bc",))) == ("success", "vbt"), "VBT's held-out episodes are Fig. 5's"
    assert SCALES["small"].steps_needed(("vbt",)) == {"vbt": SCALES["small"].total_steps("vbt")}
    results = {"table": [{"model": "vbt/iql", **row((25, 30), (25, 30))}], "key_steps": gaps([noisy(-0.1)] * 2),
               "histograms": {}}
    claims = paper_claims(results)
    assert [c["claim"] for c in claims] == ["VBT IQL: Q well below V at the missed grasp"]
    results["table"].append({"model": "success/bc", **row((15, 30), (15, 30))})
    assert [c["claim"] for c in paper_claims(results)][0] == "VBT IQL succeeds more often than Success BC"
