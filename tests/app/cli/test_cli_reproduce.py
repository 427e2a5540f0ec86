"""`vbt reproduce --scale smoke`, end to end as a user runs it: real scripted collection,
datasets, the paper's grid trained, a blinded A/B in the simulator, Figs. 4-6 and REPORT.md;
stopped after a stage and run again, it picks up there and redoes nothing."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from sqlalchemy import func, select

from app.db.migrate import open_store
from app.db.models import Checkpoint, Dataset, Episode, EvaluationEpisode
from vbt_core.study import GRID, SCALES
from vbt_core.study.claims import paper_claims

PNG = b"\x89PNG\r\n\x1a\n"


def reproduce(tmp_path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "VBT_DATABASE_URL": f"sqlite:///{tmp_path / 'vbt.db'}", "VBT_DATA_DIR": str(tmp_path)}
    return subprocess.run([sys.executable, "-m", "app.cli", "reproduce", "--scale", "smoke", "--workers", "2", *args],
                          env=env, capture_output=True, text=True, timeout=1200)


def counts(sessions) -> dict:
    with sessions() as session:
        return {table.__name__: session.scalar(select(func.count()).select_from(table))
                for table in (Episode, Dataset, Checkpoint, EvaluationEpisode)}


def test_smoke_study_runs_end_to_end_and_resumes_where_it_stopped(tmp_path):
    out = tmp_path / "study"
    first = reproduce(tmp_path, "--out", str(out), "--until", "train")
    assert first.returncode == 0, first.stderr[-3000:]
    state = json.loads((out / "state.json").read_text())
    assert state["done"] == ["collect", "datasets", "train"]
    assert list(state["checkpoints"]) == [f"{kind}/{algo}/0" for kind, algo in GRID]
    assert not (out / "REPORT.md").exists()
    sessions = open_store(f"sqlite:///{tmp_path / 'vbt.db'}")
    before = counts(sessions)
    assert before["Checkpoint"] == len(GRID) and before["EvaluationEpisode"] == 0

    rest = reproduce(tmp_path, "--out", str(out))
    assert rest.returncode == 0, rest.stderr[-3000:]
    assert f"report: {out / 'REPORT.md'}" in rest.stdout
    after = counts(sessions)
    assert (after["Episode"] - after["EvaluationEpisode"], after["Dataset"], after["Checkpoint"]) == \
        (before["Episode"], before["Dataset"], before["Checkpoint"]), "nothing collected, drawn or trained again"
    scale = SCALES["smoke"]
    assert after["EvaluationEpisode"] == scale.rollouts * len(GRID)

    results = json.loads((out / "results.json").read_text())
    assert [r["model"] for r in results["table"]] == [f"{kind}/{algo}" for kind, algo in GRID]
    assert {r["rollouts"] for r in results["table"]} == {scale.rollouts}
    with_q = [f"{kind}/{algo}" for kind, algo in GRID if algo != "bc"]
    assert list(results["key_steps"]["models"]) == with_q and results["key_steps"]["episodes"] >= 1
    assert list(results["curves"]) == with_q
    assert results["claims"] == paper_claims(results)  # the verdicts are the rules applied to these numbers
    report = (out / "REPORT.md").read_text()
    verdicts = [line for line in report.splitlines() if line.startswith("- **")]
    assert len(verdicts) == len(results["claims"])
    assert all(line.startswith(("- **holds**", "- **does not hold**")) for line in verdicts)
    assert "scale `smoke`" in report and "not the paper's sizes" in report
    for name in ("table1.png", "fig4_values.png", "fig5_key_steps.png", "fig6_histograms.png"):
        assert (out / name).read_bytes()[:8] == PNG and f"]({name})" in report

    again = reproduce(tmp_path, "--out", str(out))
    assert again.returncode == 0 and counts(sessions) == after, "a finished study does nothing more"

    other = reproduce(tmp_path, "--out", str(out), "--seeds", "2")
    assert other.returncode != 0 and "holds a study with other settings" in other.stderr

    two_seeds = reproduce(tmp_path, "--out", str(tmp_path / "two-seeds"), "--seeds", "2", "--until", "datasets")
    assert two_seeds.returncode == 0, two_seeds.stderr[-3000:]
    assert counts(sessions)["Dataset"] == after["Dataset"], "the same draws are reused by a study with more seeds"
