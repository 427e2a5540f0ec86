"""The paper's claims, each read off the study's measured numbers as holds / does not hold.

A difference of two success rates holds when it is in the paper's direction by more than two
standard errors of the difference (the two-proportion z-test's pooled s.e., so that 2 of 2
against 0 of 2 is not a result); a value gap holds when the mean Q - V is below zero by more than
two standard errors over the held-out episodes. The rule is fixed here, before any number
is seen, and the line says how far each figure is from it."""

from __future__ import annotations

import math

from vbt_core.study.plan import LABELS

Z = 2.0  # standard errors a difference must clear


def model_name(key: str) -> str:
    kind, algo = key.split("/")
    return f"{LABELS[kind]} {algo.upper()}"


def pooled_se(a: dict, b: dict) -> float:
    """The standard error of rate(a) - rate(b) if both came from one rate (the null)."""
    p = (a["successes"] + b["successes"]) / (a["rollouts"] + b["rollouts"])
    return math.sqrt(p * (1 - p) * (1 / a["rollouts"] + 1 / b["rollouts"]))


def rate_claim(table: dict[str, dict], better: str, worse: str, paper: str) -> dict:
    """`better` beats `worse` in the A/B (keys "dataset/algo" of `table`)."""
    a, b = table[better], table[worse]
    diff = a["rate"] - b["rate"]
    se = pooled_se(a, b)
    holds = se > 0 and diff > Z * se
    return {"claim": f"{model_name(better)} succeeds more often than {model_name(worse)}", "paper": paper,
            "holds": holds,
            "measured": f"{a['rate']:.0%} of {a['rollouts']} against {b['rate']:.0%} of {b['rollouts']}: "
                        f"{diff * 100:+.0f} points, " + (f"{diff / se:+.1f} s.e. (the rule: more than {Z:g})" if se else "no spread")}


def best_claim(table: dict[str, dict], best: str, paper: str) -> dict:
    ranked = sorted(table, key=lambda k: table[k]["rate"], reverse=True)
    runner_up = next(k for k in ranked if k != best)
    return {"claim": f"{model_name(best)} is the best of all models", "paper": paper,
            "holds": ranked[0] == best and table[best]["rate"] > table[runner_up]["rate"],
            "measured": f"{model_name(best)} {table[best]['rate']:.0%}; the best other, "
                        f"{model_name(runner_up)}, {table[runner_up]['rate']:.0%}"}


def gap_claim(key_steps: dict[str, dict], model: str, kind: str, paper: str) -> dict:
    """Mean Q - V at key step `kind` is below zero beyond Z standard errors."""
    gap = key_steps[model][kind]["gap"]
    label = kind.replace("_", " ")
    if gap["mean"] is None or gap["se"] is None:
        return {"claim": f"{model_name(model)}: Q below V at the {label}", "paper": paper, "holds": False,
                "measured": f"too few held-out episodes ({gap['n']})"}
    se = max(gap["se"], 1e-12)
    return {"claim": f"{model_name(model)}: Q well below V at the {label}", "paper": paper,
            "holds": gap["mean"] < -Z * se,
            "measured": f"Q - V = {gap['mean']:+.3f} +- {gap['se']:.3f} over {gap['n']} episodes "
                        f"({gap['mean'] / se:+.1f} s.e.)"}


def overfit_claim(histograms: dict[str, dict], overfits: str, generalises: str, paper: str) -> dict:
    """The train / held-out Q distributions are further apart (Wasserstein-1) for `overfits`."""
    a, b = histograms[overfits]["w1"], histograms[generalises]["w1"]
    return {"claim": f"{model_name(overfits)}'s Q overfits its training data more than "
                     f"{model_name(generalises)}'s", "paper": paper, "holds": a > b,
            "measured": f"train/held-out Wasserstein-1 distance of Q {a:.3f} against {b:.3f}"}


def paper_claims(results: dict) -> list[dict]:
    """Every claim the study can check, from `results` (app/services/reproduce.py's shape);
    a study of some models only (`--only`) checks the claims about those alone."""
    table = {row["model"]: row for row in results["table"]}
    key_steps, histograms = results["key_steps"]["models"], results["histograms"]
    checks = [
        ((table, "vbt/iql", "success/bc"), lambda: rate_claim(table, "vbt/iql", "success/bc",
                                                              "Table 1: 79 +- 3% against 66 +- 4% (+13)")),
        ((table, "vbt/iql", "success/iql"), lambda: rate_claim(table, "vbt/iql", "success/iql",
                                                               "Table 1: 79 +- 3% against 69 +- 3% (+10)")),
        ((table, "vbt/bc", "success/bc"), lambda: rate_claim(table, "vbt/bc", "success/bc",
                                                             "Table 1: 73 +- 3% against 66 +- 4%")),
    ]
    if len(table) > 1:
        checks.append(((table, "vbt/iql"), lambda: best_claim(table, "vbt/iql", "Table 1: VBT IQL 79%, the highest")))
    for model in ("vbt/iql", "vbt/awac"):
        checks.append(((key_steps, model), lambda m=model: gap_claim(
            key_steps, m, "missed_grasp", "Fig. 5: VBT's Q at the missed grasp substantially lower than V")))
    for model in ("success/iql", "coverage-success/iql", "play-success/iql"):
        checks.append(((key_steps, model), lambda m=model: gap_claim(
            key_steps, m, "recovery_open", "Fig. 5: the baselines have much lower Q than V at the open gripper")))
    checks.append(((histograms, "coverage-success/iql", "vbt/iql"), lambda: overfit_claim(
        histograms, "coverage-success/iql", "vbt/iql",
        "Fig. 6: Coverage+Success's Q distributions differ between train and held-out; VBT's do not")))
    return [claim() for (source, *models), claim in checks if all(m in source for m in models)]
