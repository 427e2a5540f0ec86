"""REPORT.md: the settings, the verdict on each claim and the seeds it would take, Table 1, the figures, as measured."""

from __future__ import annotations

from pathlib import Path

from vbt_core.learn.analysis import KEY_KINDS
from vbt_core.study.claims import model_name, power_line


def _pct(rate: float | None, se: float | None) -> str:
    return "-" if rate is None else f"{rate:.0%} +- {(se or 0.0):.0%}"


def _mean_se(value: dict) -> str:
    if value["mean"] is None:
        return "-"
    return f"{value['mean']:.3f}" + ("" if value["se"] is None else f" +- {value['se']:.3f}")


def _seeds(scale: dict) -> str:
    claim = scale.get("claim_seeds")
    if not claim or claim == scale["seeds"]:
        return str(scale["seeds"])
    return f"{claim} for VBT IQL, VBT BC, Success BC and Success IQL (Table 1's claims compare them), {scale['seeds']} for the others"


def _figure(title: str, figures: dict[str, str], name: str) -> list[str]:
    """The figure's lines; a study of some models (`--only`) may have none to draw."""
    if name not in figures:
        return ["", f"({title}: not drawn; this study ran none of its models.)", ""]
    return ["", f"![{title}]({figures[name]})", ""]


def write_report(out: Path, results: dict, claims: list[dict], figures: dict[str, str]) -> Path:
    settings, scale = results["settings"], results["settings"]["scale"]
    lines = [f"# VBT study in simulation: scale `{scale['name']}`", ""]
    if scale["name"] != "paper":
        lines += [f"This is the `{scale['name']}` scale, not the paper's sizes (10,000-step datasets, "
                  "700,000 gradient steps, a real robot): read its verdicts as this scale's.", ""]
    lines += ["## Settings", "", "| setting | value |", "|---|---|"]
    train = settings["train"]
    rows = [("training steps per dataset", scale["train_steps_per_dataset"]),
            ("gradient steps per model", scale["grad_steps"]),
            ("seeds per model", _seeds(scale)), ("A/B rollouts per seed", scale["rollouts_per_seed"]),
            ("held out", f"{scale['heldout']:.0%} of each dataset's episodes, VBT {scale['vbt_heldout']:.0%}"),
            ("network preset", scale["preset"]), ("batch size", train["batch_size"]),
            ("beta (advantage multiplier)", train["beta"]), ("IQL expectile", train["expectile"]),
            ("AWAC weights", train["awac_weights"]), ("gamma", train["gamma"]),
            ("image encoders", train.get("encoders", "shared") + (" (one for pi, Q and V, trained by Q)"
                                                                if train.get("encoders", "shared") == "shared"
                                                                else " (pi and V each with their own)")),
            ("label source", settings["label_source"]), ("study seed", settings["seed"]),
            ("VBT's deliberate misses (scripted, drawn per episode)",
             ", ".join(f"{mode} {share:.0%}" for mode, share in settings.get("vbt_miss_mix", {"far": 1.0}).items())),
            ("models", ", ".join(settings.get("only", [])) or "the paper's grid"),
            ("levers (TrainConfig fields set for every model)",
             ", ".join(f"{k}={v}" for k, v in settings.get("train_overrides", {}).items()) or "none")]
    lines += [f"| {name} | {value} |" for name, value in rows]
    lines += ["", "Datasets (train split / held out, in steps and episodes):", "",
              "| dataset | version | train steps | train episodes | held-out steps | held-out episodes |",
              "|---|---|---|---|---|---|"]
    for kind, d in settings["datasets"].items():
        lines.append(f"| {d['name']} | {d['version']} | {d['train_steps']} | {d['train_episodes']} | "
                     f"{d['heldout_steps']} | {d['heldout_episodes']} |")
    lines += ["", "## The paper's claims, as measured here", ""]
    lines += [f"- **{c['verdict']}**: {c['claim']}. Measured: {c['measured']}. Paper: {c['paper']}." for c in claims]
    lines += ["", power_line({row["model"]: row for row in results["table"]})]
    lines += ["", "## Table 1: blinded A/B in the simulator", "",
              "Success as the simulator judges it (the shirt lifted past 80%); seeds pooled, each seed beside.", "",
              "| model | success | rollouts | per seed |", "|---|---|---|---|"]
    for row in results["table"]:
        seeds = ", ".join(f"s{s['seed']}: {s['successes']}/{s['rollouts']}" for s in row["seeds"])
        lines.append(f"| {model_name(row['model'])} | {_pct(row['rate'], row['se'])} | {row['rollouts']} | {seeds} |")
    lines += [*_figure("Table 1", figures, "table"),
              "## Fig. 5: Q and V at the key steps", "",
              f"Over the same {results['key_steps']['episodes']} held-out VBT episodes for every model "
              "(each model's Q and V averaged over its seeds first); mean +- s.e.; G, the return the "
              "episode realised from that step, is what Q should predict.", "",
              "| model | " + " | ".join(f"{k} Q | {k} V | {k} G | {k} Q-V" for k in KEY_KINDS) + " |",
              "|---|" + "---|" * (4 * len(KEY_KINDS))]
    for model, steps in results["key_steps"]["models"].items():
        cells = [_mean_se(steps[k][part]) if part in steps[k] else "n/a" for k in KEY_KINDS for part in ("q", "v", "g", "gap")]
        lines.append(f"| {model_name(model)} | " + " | ".join(cells) + " |")
    lines += [*_figure("Fig. 5", figures, "key_steps")]
    calibrated = results["key_steps"].get("calibration", {})
    if calibrated:
        lines += ["## The critic against the realised return", "",
                  "G is the discounted return-to-go each held-out VBT step realised (its stored rewards, "
                  f"gamma {train['gamma']}); a critic that predicts returns has Q - G near 0. Over every step "
                  "of the key-step episodes, and at each key step:", "",
                  "| model | mean Q - G | mean abs(Q - G) | " + " | ".join(f"{k} Q - G" for k in KEY_KINDS) + " |",
                  "|---|---|---|" + "---|" * len(KEY_KINDS)]
        for model, c in calibrated.items():
            at = [c["key_steps"][k]["mean_q_minus_g"] for k in KEY_KINDS]
            lines.append(f"| {model_name(model)} | {c['overall']['mean_q_minus_g']:+.3f} | "
                         f"{c['overall']['mean_abs_q_minus_g']:.3f} | "
                         + " | ".join("n/a" if x is None else f"{x:+.3f}" for x in at) + " |")
        lines += _figure("Calibration", figures, "calibration")
    lines += ["## Fig. 4: Q and V over one held-out VBT episode", *_figure("Fig. 4", figures, "curves"),
              "## Fig. 6: Q on train and held-out transitions", "",
              "| model | train mean Q | held-out mean Q | Wasserstein-1 | KS statistic |", "|---|---|---|---|---|"]
    for model, h in results["histograms"].items():
        lines.append(f"| {model_name(model)} | {h['train']['mean']:.3f} | {h['heldout']['mean']:.3f} | "
                     f"{h['w1']:.3f} | {h['ks']:.3f} |")
    lines += [*_figure("Fig. 6", figures, "histograms"), "## Time per stage", "",
              "| stage | seconds |", "|---|---|"]
    lines += [f"| {stage} | {seconds:.0f} |" for stage, seconds in results["timings"].items()]
    total = sum(results["timings"].values())
    lines += [f"| all stages | {total:.0f} ({total / 60:.1f} minutes) |"]
    lines += ["", "The numbers behind every figure are in `results.json` beside this file.", ""]
    path = out / "REPORT.md"
    path.write_text("\n".join(lines))
    return path
