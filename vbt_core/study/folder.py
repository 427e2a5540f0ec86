"""A study's folder: where `vbt reproduce` (and its job) keeps state.json, results.json, the
figures and REPORT.md, what of it may be served, and where a job keeps a copy in the artifact
store (the API reads it there, and a worker on another machine resumes from it)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path


FIGURES = {"table": "table1.png", "curves": "fig4_values.png", "key_steps": "fig5_key_steps.png",
           "histograms": "fig6_histograms.png", "calibration": "calibration.png"}
FILES = ("REPORT.md", "results.json", *FIGURES.values())
SYNCED = ("state.json", *FILES)  # what a study job keeps in the artifact store


def study_name(scale: str, seeds: int | None = None, seed: int = 0) -> str:
    """A study's name: one per scale, seed count (None: the scale's own) and seed, so a run
    with other settings never meets another's state."""
    name = f"study-{scale}"
    if seeds is not None:
        name += f"-{seeds}seeds"
    if seed:
        name += f"-seed{seed}"
    return name


def study_folder(data_dir: Path, scale: str, seeds: int | None = None, seed: int = 0) -> Path:
    """The default folder of a study, in the data folder."""
    return Path(data_dir) / study_name(scale, seeds, seed)


def study_key(folder: Path | str) -> str:
    """Where a study folder's (or name's) files live in the artifact store (app/artifacts.py)."""
    return f"studies/{Path(folder).name}"


def read_study(read: Callable[[str], bytes | None], present: Callable[[str], bool]) -> dict:
    """{"done": stages finished, "claims": the verdicts once reported, "files": those present},
    from `read(name)` (a file's bytes, or None where it is not written yet) and `present(name)`."""
    state, results = read("state.json"), read("results.json")
    return {"done": json.loads(state)["done"] if state else [],
            "claims": json.loads(results).get("claims", []) if results else [],
            "files": [name for name in FILES if present(name)]}
