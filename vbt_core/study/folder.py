"""A study's folder: where `vbt reproduce` (and its job) keeps state.json, results.json, the
figures and REPORT.md, and what of it may be served."""

from __future__ import annotations

import json
from pathlib import Path


FIGURES = {"table": "table1.png", "curves": "fig4_values.png", "key_steps": "fig5_key_steps.png",
           "histograms": "fig6_histograms.png", "calibration": "calibration.png"}
FILES = ("REPORT.md", "results.json", *FIGURES.values())


def study_folder(data_dir: Path, scale: str, seeds: int | None = None, seed: int = 0) -> Path:
    """The default folder of a study: one per scale, seed count (None: the scale's own) and
    seed, so a run with other settings never meets another's state."""
    name = f"study-{scale}"
    if seeds is not None:
        name += f"-{seeds}seeds"
    if seed:
        name += f"-seed{seed}"
    return Path(data_dir) / name


def read_study(folder: Path) -> dict:
    """{"done": stages finished, "claims": the verdicts once reported, "files": those present}."""
    folder = Path(folder)
    state = json.loads((folder / "state.json").read_text()) if (folder / "state.json").exists() else {}
    results = json.loads((folder / "results.json").read_text()) if (folder / "results.json").exists() else {}
    return {"done": state.get("done", []), "claims": results.get("claims", []),
            "files": [name for name in FILES if (folder / name).exists()]}
