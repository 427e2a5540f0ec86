"""The claim rules: a rate difference holds past two standard errors in the paper's
direction, a value gap when Q - V is below zero past two standard errors, overfitting when
the train/held-out distance is the larger; and the scales keep the datasets' train splits equal."""

from __future__ import annotations

import pytest

from vbt_core.study import SCALES
from vbt_core.study.claims import gap_claim, overfit_claim, rate_claim
from vbt_core.study.plan import DATASETS


def row(successes: int, rollouts: int) -> dict:
    return {"successes": successes, "rollouts": rollouts, "rate": successes / rollouts}


@pytest.mark.parametrize("better, worse, holds", [
    ((54, 60), (30, 60), True),  # 90% against 50%: about 5 s.e.
    ((36, 60), (30, 60), False),  # +10 points at n = 60: under 2 s.e.
    ((30, 60), (54, 60), False),  # the other way round
    ((2, 2), (0, 2), False),  # +100 points of 2 rollouts each: 2.0 s.e., not past
    ((0, 5), (0, 5), False),  # no spread at all
])
def test_a_rate_difference_holds_only_past_two_standard_errors(better, worse, holds):
    claim = rate_claim({"vbt/iql": row(*better), "success/bc": row(*worse)}, "vbt/iql", "success/bc", "paper")
    assert claim["holds"] is holds, claim["measured"]
    assert claim["claim"] == "VBT IQL succeeds more often than Success BC"


def gap(mean, se, n=30):
    return {"vbt/iql": {"missed_grasp": {"gap": {"mean": mean, "se": se, "n": n}}}}


def test_a_value_gap_holds_when_q_is_below_v_past_two_standard_errors():
    assert gap_claim(gap(-0.10, 0.02), "vbt/iql", "missed_grasp", "p")["holds"]
    assert not gap_claim(gap(-0.03, 0.02), "vbt/iql", "missed_grasp", "p")["holds"]
    assert not gap_claim(gap(+0.10, 0.02), "vbt/iql", "missed_grasp", "p")["holds"]
    too_few = gap_claim(gap(-1.0, None, n=1), "vbt/iql", "missed_grasp", "p")
    assert not too_few["holds"] and "too few" in too_few["measured"]


def test_overfitting_compares_train_to_held_out_distances():
    hist = {"coverage-success/iql": {"w1": 0.2}, "vbt/iql": {"w1": 0.05}}
    assert overfit_claim(hist, "coverage-success/iql", "vbt/iql", "p")["holds"]
    assert not overfit_claim(hist, "vbt/iql", "coverage-success/iql", "p")["holds"]


@pytest.mark.parametrize("scale", list(SCALES.values()), ids=list(SCALES))
def test_every_dataset_trains_on_the_scales_steps_and_needs_are_covered(scale):
    for kind in DATASETS:
        assert scale.total_steps(kind) * (1 - scale.holdout(kind)) == pytest.approx(scale.train_steps_per_dataset, abs=1)
    needed = scale.steps_needed()
    assert needed["success"] == scale.total_steps("success")  # the most any dataset draws of it
    assert needed["coverage"] == round(0.5 * scale.total_steps("coverage-success"))
