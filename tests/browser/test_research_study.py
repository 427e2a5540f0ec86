"""The paper's study at `--scale smoke`, end to end the way a researcher takes it: started in a
shell (`vbt reproduce --until train`), finished from the research page as a worker job that
resumes where the command stopped, its claims and figures on the page; real scripted
collection, training, a blinded A/B in the simulator, Figs. 4-6 and REPORT.md. Run again, it
redoes nothing; a study with more seeds reuses the same dataset draws."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest
from sqlalchemy import func, select

from app.db.migrate import open_store
from app.db.models import Checkpoint, Dataset, Episode, EvaluationEpisode, Job
from tests.conftest import start_server
from vbt_core.study import GRID, SCALES
from vbt_core.study.claims import paper_claims
from vbt_core.study.plan import DATASETS

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    live = start_server(tmp_path_factory.mktemp("study"))
    yield live
    live.stop()


def counts(sessions) -> dict:
    with sessions() as session:
        return {table.__name__: session.scalar(select(func.count()).select_from(table))
                for table in (Episode, Dataset, Checkpoint, EvaluationEpisode)}


def test_smoke_study_from_the_shell_and_the_research_page(browser, server, tmp_path):
    first = server.vbt("reproduce", "--scale", "smoke", "--until", "train")
    assert first.returncode == 0, first.stderr[-3000:]
    out = server.data_dir / "study-smoke"
    state = json.loads((out / "state.json").read_text())
    assert state["done"] == ["collect", "datasets", "train"]
    assert list(state["checkpoints"]) == [f"{kind}/{algo}/0" for kind, algo in GRID]
    sessions = open_store(server.database_url)
    before = counts(sessions)
    assert before["Checkpoint"] == len(GRID) and before["EvaluationEpisode"] == 0

    page = browser.new_page()
    page.goto(server.api + "/research.html")
    page.fill("#token", server.add_user("rosa", "researcher"))
    page.click("#login-form button")
    page.select_option("#study-scale", "smoke")
    page.click("#study-form button")
    page.wait_for_selector("#study-claims li", timeout=900_000)  # the worker resumed and reported
    page.wait_for_function("document.querySelectorAll('#study-figures img').length === 5 && "
                           "[...document.querySelectorAll('#study-figures img')].every(i => i.naturalWidth > 0)")
    assert "stages done: collect, datasets, train, evaluate, analyse, report" in page.text_content("#study-status")
    shown = page.eval_on_selector_all("#study-claims li", "items => items.map(i => i.textContent)")
    with sessions() as session:
        job = session.scalar(select(Job).where(Job.kind == "reproduce"))
        assert (job.status, job.progress) == ("done", 1.0)
        assert [m["stage"] for m in job.metrics] == ["evaluate", "analyse", "report"], "resumed at evaluate"

    after = counts(sessions)
    assert (after["Episode"] - after["EvaluationEpisode"], after["Dataset"], after["Checkpoint"]) == \
        (before["Episode"], before["Dataset"], before["Checkpoint"]), "nothing collected, drawn or trained again"
    assert after["EvaluationEpisode"] == SCALES["smoke"].rollouts_per_seed * len(GRID)
    results = json.loads((out / "results.json").read_text())
    assert [r["model"] for r in results["table"]] == [f"{kind}/{algo}" for kind, algo in GRID]
    assert {r["rollouts"] for r in results["table"]} == {SCALES["smoke"].rollouts_per_seed}
    with_q = [f"{kind}/{algo}" for kind, algo in GRID if algo != "bc"]
    assert list(results["key_steps"]["models"]) == with_q and results["key_steps"]["episodes"] >= 1
    assert list(results["key_steps"]["per_seed"]) == with_q  # each seed's Q - V, for the gap claims' intervals
    assert list(results["curves"]) == with_q
    assert results["claims"] == paper_claims(results)  # the verdicts are the rules applied to these numbers
    assert shown == [f"{c['verdict']}: {c['claim']}. Measured: {c['measured']}. "
                     f"Paper: {c['paper']}." for c in results["claims"]]
    report = (out / "REPORT.md").read_text()
    verdicts = [line for line in report.splitlines() if line.startswith("- **")]
    assert len(verdicts) == len(results["claims"])
    assert [line.split("**")[1] for line in verdicts] == [c["verdict"] for c in results["claims"]]
    assert {c["verdict"] for c in results["claims"]} <= {"holds", "does not hold", "undetermined"}
    assert "\nPower: " in report
    assert "scale `smoke`" in report and "not the paper's sizes" in report
    for name in ("table1.png", "fig4_values.png", "fig5_key_steps.png", "fig6_histograms.png", "calibration.png"):
        assert (out / name).read_bytes()[:8] == PNG and f"]({name})" in report
    # The critic beside the realised return: a calibration row per model with a Q, G in Fig. 4 and 5.
    assert list(results["key_steps"]["calibration"]) == with_q
    assert "## The critic against the realised return" in report
    assert all(len(results["curves"][m]["g"]) == len(results["curves"][m]["q"]) for m in with_q)
    assert all("the critic's calibration there" in c["measured"] for c in results["claims"] if "Q well below V" in c["claim"])

    again = server.vbt("reproduce", "--scale", "smoke")
    assert again.returncode == 0 and f"report: {out / 'REPORT.md'}" in again.stdout
    assert counts(sessions) == after, "a finished study does nothing more"
    other = server.vbt("reproduce", "--scale", "smoke", "--seeds", "2", "--out", str(out))
    assert other.returncode != 0 and "holds a study with other settings" in other.stderr
    two_seeds = server.vbt("reproduce", "--scale", "smoke", "--seeds", "2", "--until", "datasets")
    assert two_seeds.returncode == 0, two_seeds.stderr[-3000:]
    assert (server.data_dir / "study-smoke-2seeds" / "state.json").exists()
    assert counts(sessions)["Dataset"] == after["Dataset"], "a study with more seeds reuses the same draws"
    bigger = server.vbt("reproduce", "--scale", "smoke", "--dataset-steps", "400", "--until", "datasets",
                        "--out", str(tmp_path / "bigger"))
    assert bigger.returncode == 0, bigger.stderr[-3000:]
    drawn = json.loads((tmp_path / "bigger" / "state.json").read_text())["datasets"]
    smoke = state["datasets"]  # drawn at the smoke scale's 240 train steps
    assert set(drawn) == set(DATASETS)
    # The budget is the whole draw's (train and held out): the hold-out splits whole episodes by
    # count, so a train split alone moves by an episode between draws.
    size = {k: d["train_steps"] + d["heldout_steps"] for k, d in drawn.items()}
    assert all(size[k] > smoke[k]["train_steps"] + smoke[k]["heldout_steps"] for k in drawn)
    with sessions() as session:
        asked = {k: session.scalar(select(Dataset.spec).where(Dataset.name == d["name"],
                                                             Dataset.version == d["version"]))["steps"]
                 for k, d in drawn.items()}
    assert asked == {k: replace(SCALES["smoke"], train_steps_per_dataset=400).total_steps(k) for k in drawn}
    refused = server.vbt("reproduce", "--scale", "smoke", "--dataset-steps", "0")
    assert refused.returncode != 0 and "--dataset-steps: expected a whole number of steps >= 1" in refused.stderr
    sessions.kw["bind"].dispose()


def test_study_routes_are_for_researchers_and_reproduce_jobs_only(server):
    status, _ = server.request("GET", "/api/jobs/999/study", server.add_user("lena", "labeler"))
    assert status == 403
    researcher = server.add_user("rex", "researcher")
    status, body = server.request("POST", "/api/jobs", researcher, {"kind": "reproduce", "scale": "huge"})
    assert status == 422 and "scale" in json.dumps(body)
    status, body = server.request("POST", "/api/jobs", researcher, {"kind": "train", "dataset": "nope", "algo": "bc"})
    assert status == 404 and "nope" in body["detail"]
    status, _ = server.request("GET", "/api/jobs/1/study/secrets.txt", researcher)
    assert status in (404, 422)
