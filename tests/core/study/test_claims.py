"""The claim rules: a rate difference holds past two standard errors in the paper's
direction, a value gap when Q - V is below zero past two standard errors, overfitting when
the train/held-out distance is the larger; and the scales keep the datasets' train splits equal."""

from __future__ import annotations

import pytest

from vbt_core.study import SCALES
from vbt_core.study.claims import gap_claim, overfit_claim, paper_claims, rate_claim
from vbt_core.study.plan import DATASETS, GRID, grid_of, kinds_of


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


def test_a_study_of_some_models_checks_only_the_claims_about_them():
    assert grid_of(("vbt/iql",)) == (("vbt", "iql"),) and len(grid_of()) == len(GRID)
    with pytest.raises(ValueError, match="models: \\['vbt/dance'\\]"):
        grid_of(("vbt/dance",))
    assert kinds_of(grid_of(("success/bc",))) == ("success", "vbt"), "VBT's held-out episodes are Fig. 5's"
    assert SCALES["small"].steps_needed(("vbt",)) == {"vbt": SCALES["small"].total_steps("vbt")}
    step = {"gap": {"mean": -0.1, "se": 0.01, "n": 30}}
    results = {"table": [{"model": "vbt/iql", **row(50, 60)}],
               "key_steps": {"models": {"vbt/iql": {"missed_grasp": step}}}, "histograms": {}}
    claims = paper_claims(results)
    assert [c["claim"] for c in claims] == ["VBT IQL: Q well below V at the missed grasp"]
    results["table"].append({"model": "success/bc", **row(30, 60)})
    assert [c["claim"] for c in paper_claims(results)][0] == "VBT IQL succeeds more often than Success BC"
