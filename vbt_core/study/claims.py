"""The paper's claims, each read off the study's measured numbers as one of three verdicts.

The rules, fixed here before any number is seen (the arithmetic is vbt_core/study/intervals.py):
every claim is a quantity with a 95% bootstrap interval over the study's sources of
uncertainty, the seeds first, since a model's seeds differ more than the models do. A
difference of success rates resamples each model's seeds and each drawn seed's rollouts; the
best model's margin is its rate less the highest other model's, replicate by replicate; a
value gap Q - V resamples seeds and held-out episodes; overfitting compares the train/held-out
Wasserstein-1 distances of Q, each split's episodes resampled. A claim holds when its interval
is clear of 0 in the paper's direction, does not hold when it is clear of 0 the other way, and
is undetermined when it spans 0: the study cannot tell. power_line says how many seeds the
paper's +13 points would need."""

from __future__ import annotations

import numpy as np
from rliable import metrics

from vbt_core.study.intervals import LEVEL, fixed_rng, gap_draws, interval, rate_draws, seeds_needed, verdict
from vbt_core.study.plan import LABELS

PAPER_DIFFERENCE = 0.13  # Table 1: VBT IQL 79% against Success BC 66%
# Table 1's pairwise claims: (better, worse, the paper's figures); plan.CLAIM_MODELS are their models.
RATE_CLAIMS = (("vbt/iql", "success/bc", "Table 1: 79 +- 3% against 66 +- 4% (+13)"),
               ("vbt/iql", "success/iql", "Table 1: 79 +- 3% against 69 +- 3% (+10)"),
               ("vbt/bc", "success/bc", "Table 1: 73 +- 3% against 66 +- 4%"))


def model_name(key: str) -> str:
    kind, algo = key.split("/")
    return f"{LABELS[kind]} {algo.upper()}"


def _result(claim: str, paper: str, found: str, bounds: tuple[float, float] | None, measured: str) -> dict:
    """A claim's dict; "holds" is kept beside the verdict for the research page and older readers."""
    return {"claim": claim, "paper": paper, "verdict": found, "interval": None if bounds is None else list(bounds),
            "holds": found == "holds", "measured": measured}


def seed_rates(row: dict) -> np.ndarray:
    """A Table 1 row's success rate seed by seed, shaped (seeds, 1): rliable's (runs, tasks)."""
    return np.array([[s["successes"] / s["rollouts"]] for s in row["seeds"]])


def _rate(row: dict) -> str:
    return f"{row['rate']:.0%} ({row['successes']}/{row['rollouts']})"


def _points(bounds: tuple[float, float]) -> str:
    return f"({LEVEL:.0%} interval over seeds and rollouts: [{bounds[0] * 100:+.0f}, {bounds[1] * 100:+.0f}] points)"


def rate_claim(table: dict[str, dict], better: str, worse: str, paper: str) -> dict:
    """`better` beats `worse` in the A/B (keys "dataset/algo" of `table`): the interval of
    rate(better) - rate(worse), from independent replicates of each."""
    a, b = table[better], table[worse]
    rng = fixed_rng()
    bounds = interval(rate_draws(a["seeds"], rng) - rate_draws(b["seeds"], rng))
    improvement = metrics.probability_of_improvement(seed_rates(a), seed_rates(b))
    claim = f"{model_name(better)} succeeds more often than {model_name(worse)}"
    return _result(claim, paper, verdict(*bounds), bounds,
                   f"{_rate(a)} against {_rate(b)}: {(a['rate'] - b['rate']) * 100:+.0f} points "
                   f"{_points(bounds)}; probability of improvement over seeds {improvement:.2f}")


def best_claim(table: dict[str, dict], best: str, paper: str) -> dict:
    """`best` beats every other model: per replicate, its rate less the highest other rate."""
    rng = fixed_rng()
    draws = {model: rate_draws(row["seeds"], rng) for model, row in table.items()}
    others = [model for model in table if model != best]
    bounds = interval(draws[best] - np.max([draws[model] for model in others], axis=0))
    runner_up = max(others, key=lambda model: table[model]["rate"])
    return _result(f"{model_name(best)} is the best of all models", paper, verdict(*bounds), bounds,
                   f"{model_name(best)} {_rate(table[best])}; the best other, {model_name(runner_up)}, "
                   f"{_rate(table[runner_up])}: {(table[best]['rate'] - table[runner_up]['rate']) * 100:+.0f} points; "
                   f"its margin over the highest of the others in each replicate {_points(bounds)}")


def gap_claim(key_steps: dict, model: str, kind: str, paper: str) -> dict:
    """Q is below V at key step `kind`: the interval of mean Q - V over seeds and held-out
    episodes (`key_steps` is results["key_steps"], its "per_seed" gaps) lies below 0."""
    gaps = np.array(key_steps["per_seed"][model][kind], dtype=float)  # (seeds, episodes)
    seeds, episodes = gaps.shape
    claim = f"{model_name(model)}: Q well below V at the {kind.replace('_', ' ')}"
    note = calibration_note(key_steps["models"][model][kind])
    if episodes < 2:
        return _result(claim, paper, "undetermined", None, f"too few held-out episodes ({episodes})" + note)
    low, high = interval(gap_draws(gaps, fixed_rng()))
    return _result(claim, paper, verdict(-high, -low), (low, high),
                   f"Q - V = {gaps.mean():+.3f} over {episodes} episodes and {seeds} seed{'s' if seeds > 1 else ''} "
                   f"({LEVEL:.0%} interval over seeds and episodes: [{low:+.3f}, {high:+.3f}])" + note)


def calibration_note(at: dict) -> str:
    """How far the critic's Q is from the realised return there, beside a Fig. 5 verdict."""
    if "q_minus_g" not in at or at["q_minus_g"]["mean"] is None:
        return ""
    return (f"; the critic's calibration there: Q {at['q']['mean']:.3f} against the realised return G "
            f"{at['g']['mean']:.3f} (Q - G {at['q_minus_g']['mean']:+.3f})")


def overfit_claim(histograms: dict[str, dict], overfits: str, generalises: str, paper: str) -> dict:
    """The train / held-out Q distributions are further apart (Wasserstein-1) for `overfits`:
    the interval of W1(overfits) - W1(generalises) from each one's episode-level replicates."""
    a, b = histograms[overfits], histograms[generalises]
    bounds = interval(np.array(a["w1_draws"]) - np.array(b["w1_draws"]))
    return _result(f"{model_name(overfits)}'s Q overfits its training data more than {model_name(generalises)}'s",
                   paper, verdict(*bounds), bounds,
                   f"train/held-out Wasserstein-1 distance of Q {a['w1']:.3f} against {b['w1']:.3f}: "
                   f"{a['w1'] - b['w1']:+.3f} ({LEVEL:.0%} interval over seed 0's training and held-out episodes: "
                   f"[{bounds[0]:+.3f}, {bounds[1]:+.3f}])")


def power_line(table: dict[str, dict]) -> str:
    """How many seeds a model would need for the paper's +13 points, given this study's spread
    of seed rates (each model's seed variance, averaged over the models with two seeds or more),
    against the fewest seeds of a model Table 1's claims compare."""
    spread = [np.var(rates, ddof=1) for rates in map(seed_rates, table.values()) if len(rates) >= 2]
    if not spread:
        return ("Power: no model has two seeds, so the seed-to-seed spread of success rates is unknown, "
                f"and so are the seeds the paper's +{PAPER_DIFFERENCE * 100:.0f} points would need.")
    sd = float(np.sqrt(np.mean(spread)))
    compared = {m for better, worse, _ in RATE_CLAIMS for m in (better, worse)} & set(table) or set(table)
    needed, have = seeds_needed(sd, PAPER_DIFFERENCE), min(len(table[m]["seeds"]) for m in compared)
    return (f"Power: a seed's success rate has a seed-to-seed standard deviation of {sd * 100:.0f} points "
            f"(pooled over {len(spread)} models); calling the paper's +{PAPER_DIFFERENCE * 100:.0f} points at 80% "
            f"power (two-sided 5%) needs {needed} seeds per model, and this study has {have} of each model "
            "Table 1's claims compare: "
            + ("enough." if have >= needed else "too few."))


def paper_claims(results: dict) -> list[dict]:
    """Every claim the study can check, from `results` (app/services/reproduce.py's shape);
    a study of some models only (`--only`) checks the claims about those alone."""
    table = {row["model"]: row for row in results["table"]}
    key_steps, histograms = results["key_steps"], results["histograms"]
    checks = [((table, better, worse), lambda b=better, w=worse, p=paper: rate_claim(table, b, w, p))
              for better, worse, paper in RATE_CLAIMS]
    if len(table) > 1:
        checks.append(((table, "vbt/iql"), lambda: best_claim(table, "vbt/iql", "Table 1: VBT IQL 79%, the highest")))
    for model in ("vbt/iql", "vbt/awac"):
        checks.append(((key_steps["per_seed"], model), lambda m=model: gap_claim(
            key_steps, m, "missed_grasp", "Fig. 5: VBT's Q at the missed grasp substantially lower than V")))
    for model in ("success/iql", "coverage-success/iql", "play-success/iql"):
        checks.append(((key_steps["per_seed"], model), lambda m=model: gap_claim(
            key_steps, m, "recovery_open", "Fig. 5: the baselines have much lower Q than V at the open gripper")))
    checks.append(((histograms, "coverage-success/iql", "vbt/iql"), lambda: overfit_claim(
        histograms, "coverage-success/iql", "vbt/iql",
        "Fig. 6: Coverage+Success's Q distributions differ between train and held-out; VBT's do not")))
    return [claim() for (source, *models), claim in checks if all(m in source for m in models)]
