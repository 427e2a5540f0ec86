"""The report's figures as PNG files (matplotlib, no display), drawn from the study's results
JSON so that a figure can always be redrawn from the numbers beside it."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: no display here, and none needed
import matplotlib.pyplot as plt  # noqa: E402

from vbt_core.learn.analysis import KEY_KINDS  # noqa: E402
from vbt_core.study.claims import model_name  # noqa: E402

EVENT_COLOURS = {"missed_grasp": "tab:red", "recovery_open": "tab:orange", "successful_grasp": "tab:green"}


def _grid(count: int, width: float = 3.2, height: float = 2.6):
    cols = min(4, count)
    rows = -(-count // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, height * rows), squeeze=False)
    for ax in axes.flat[count:]:
        ax.set_visible(False)
    return fig, list(axes.flat)


def value_curves(curves: dict[str, dict], path: Path) -> Path:
    """Fig. 4: Q(s_t, a_t) and V(s_t) over one held-out VBT episode, beside the return G_t
    the episode realised, one panel per model."""
    fig, axes = _grid(len(curves))
    for ax, (model, curve) in zip(axes, curves.items()):
        ax.plot(curve["q"], label="Q", color="tab:blue")
        ax.plot(curve["v"], label="V", color="tab:gray", linestyle="--")
        if "g" in curve:  # results from before the return was drawn have none
            ax.plot(curve["g"], label="G (realised)", color="black", linestyle=":")
        for event in curve["key_events"]:
            ax.axvline(event["step"], color=EVENT_COLOURS.get(event["kind"], "black"), alpha=0.6, linewidth=1)
        ax.set_title(model_name(model), fontsize=9)
        ax.set_xlabel("step", fontsize=8)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"Q and V over held-out VBT episode {next(iter(curves.values()))['episode_id']} "
                 "(red: missed grasp, orange: recovery, green: successful grasp)", fontsize=9)
    return _save(fig, path)


def key_step_bars(key_steps: dict, path: Path) -> Path:
    """Fig. 5: mean Q and V +- s.e. at the three key steps, one panel per model."""
    models = key_steps["models"]
    fig, axes = _grid(len(models))
    for ax, (model, steps) in zip(axes, models.items()):
        for offset, part, colour in ((-0.18, "q", "tab:blue"), (0.18, "v", "tab:gray")):
            means = [steps[k][part]["mean"] or 0.0 for k in KEY_KINDS]
            errors = [steps[k][part]["se"] or 0.0 for k in KEY_KINDS]
            ax.bar([i + offset for i in range(len(KEY_KINDS))], means, width=0.36, yerr=errors,
                   color=colour, label=part.upper(), capsize=2)
        ax.set_xticks(range(len(KEY_KINDS)), ["miss", "recovery", "grasp"], fontsize=8)
        ax.set_title(model_name(model), fontsize=9)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"Q and V at the key steps of {key_steps['episodes']} held-out VBT episodes "
                 "(mean +- s.e.)", fontsize=9)
    return _save(fig, path)


def calibration_curves(calibrated: dict[str, dict], path: Path) -> Path:
    """Q against the realised return G on the held-out VBT episodes, in bins of G, one panel
    per model: a calibrated critic lies on the diagonal."""
    fig, axes = _grid(len(calibrated))
    for ax, (model, c) in zip(axes, calibrated.items()):
        bins = c["bins"]
        points = [(g, q) for g, q in zip(bins["mean_g"], bins["mean_q"]) if g is not None]
        low = min(min(p) for p in points)
        high = max(max(p) for p in points)
        ax.plot([low, high], [low, high], color="tab:gray", linewidth=1)
        ax.plot([p[0] for p in points], [p[1] for p in points], marker="o", color="tab:blue")
        ax.set_title(f"{model_name(model)}: Q - G {c['overall']['mean_q_minus_g']:+.2f}", fontsize=9)
        ax.set_xlabel("G (realised return)", fontsize=8)
        ax.set_ylabel("mean Q", fontsize=8)
    fig.suptitle("Calibration: mean Q against the realised return G, in bins of G (held-out VBT episodes)", fontsize=9)
    return _save(fig, path)


def q_histograms(histograms: dict[str, dict], path: Path) -> Path:
    """Fig. 6: Q over the training data against Q over held-out data, one row per model."""
    fig, axes = plt.subplots(len(histograms), 2, figsize=(7, 2.4 * len(histograms)), squeeze=False)
    for row, (model, hist) in zip(axes, histograms.items()):
        edges = hist["edges"]
        for ax, split in zip(row, ("train", "heldout")):
            ax.stairs(hist[split]["density"], edges, fill=True, alpha=0.7)
            ax.set_title(f"{model_name(model)}: {split} (n={hist[split]['n']})", fontsize=9)
            ax.set_xlabel("Q", fontsize=8)
    fig.suptitle("Q on train and held-out transitions (shares per bin)", fontsize=9)
    return _save(fig, path)


def success_rates(table: list[dict], path: Path) -> Path:
    """Table 1 as bars: success rate +- s.e. per model, seeds pooled, each seed's rate a dot."""
    fig, ax = plt.subplots(figsize=(8, 3))
    for i, row in enumerate(table):
        ax.bar(i, row["rate"], yerr=row["se"], color="tab:blue", capsize=3)
        ax.scatter([i] * len(row["seeds"]), [s["rate"] for s in row["seeds"]], color="black", s=8, zorder=3)
    ax.set_xticks(range(len(table)), [model_name(r["model"]) for r in table], rotation=30, ha="right", fontsize=8)
    ax.set_ylim(0, 1)
    ax.set_ylabel("success rate")
    fig.suptitle("Blinded A/B in the simulator (seeds pooled; dots: each seed)", fontsize=9)
    return _save(fig, path)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
