"""`vbt db upgrade`, `vbt episodes --json`, `vbt dataset create|list` on a real database."""

from __future__ import annotations

import json

import pytest
from sqlalchemy import func, select
from store_helpers import SIM_CONFIG, record_synthetic, synthetic_obs, synthetic_step

from app.cli import main
from app.db.migrate import current_revision, head_revision, open_store
from app.db.models import Dataset
from app.db.recorder import EpisodeRecorder
from vbt_core.protocols.events import KeyEvent


def run(capsys, *argv: str):
    code = main(list(argv))
    return code, capsys.readouterr().out


def test_db_upgrade_creates_the_default_database_on_a_laptop(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("VBT_DATABASE_URL", raising=False)
    code, out = run(capsys, "db", "upgrade")
    assert code == 0 and "sqlite:///./vbt-data/vbt.db" in out
    assert current_revision("sqlite:///./vbt-data/vbt.db") == head_revision()


def test_episodes_json(db_url, capsys):
    sessions = open_store(db_url)
    first = record_synthetic(sessions, "vbt", 4, seed=5)
    rec = EpisodeRecorder(sessions, "scripted")
    rec.start("coverage", 6, SIM_CONFIG, synthetic_obs(6, 0))
    rec.record(synthetic_step(0, {"dx": 0.0, "dy": 0.0, "dz": 0.0, "gripper": 1, "terminate": 0},
                              synthetic_obs(6, 1), key_events=[KeyEvent(0, "missed_grasp")]))
    code, out = run(capsys, "episodes", "--json")
    assert code == 0
    episodes = json.loads(out)
    assert [e["id"] for e in episodes] == [first, first + 1]
    assert {k: episodes[0][k] for k in ("protocol", "status", "num_steps", "success", "seed")} == \
        {"protocol": "vbt", "status": "complete", "num_steps": 4, "success": True, "seed": 5}
    assert episodes[0]["lift_fraction"] == pytest.approx(0.9)
    assert episodes[1]["key_events"] == [{"step": 0, "kind": "missed_grasp"}]
    _, out = run(capsys, "episodes", "--protocol", "coverage", "--json")
    assert [e["protocol"] for e in json.loads(out)] == ["coverage"]
    code, out = run(capsys, "episodes")
    assert code == 0 and "missed_grasp@0" in out


def test_dataset_create_and_list(db_url, capsys):
    sessions = open_store(db_url)
    for seed in range(6):
        record_synthetic(sessions, "vbt", 10, seed)
    code, out = run(capsys, "dataset", "create", "vbt-small", "--mix", "vbt=1.0", "--steps", "50",
                    "--holdout", "0.2", "--seed", "3", "--json")
    created = json.loads(out)
    assert code == 0 and created["version"] == 1 and created["train_steps"] + created["heldout_steps"] == 50
    run(capsys, "dataset", "create", "vbt-small", "--mix", "vbt=1.0", "--steps", "50")
    _, out = run(capsys, "dataset", "list", "--json")
    assert [(d["name"], d["version"]) for d in json.loads(out)] == [("vbt-small", 1), ("vbt-small", 2)]


@pytest.mark.parametrize("argv, message", [
    (["--mix", "vbt=0.7", "--steps", "50"], "mix: shares must sum to 1"),
    (["--mix", "dance=1", "--steps", "50"], "allowed: vbt, success, coverage, play"),
    (["--mix", "vbt=1", "--steps", "5000"], "needs 5000 steps"),
    (["--mix", "vbt=1", "--steps", "50", "--holdout", "2"], "holdout"),
])
def test_dataset_create_bad_input_is_named_and_stores_nothing(db_url, capsys, argv, message):
    sessions = open_store(db_url)
    record_synthetic(sessions, "vbt", 10, 0)
    with pytest.raises(SystemExit) as failure:
        main(["dataset", "create", "d", *argv])
    assert message in str(failure.value)
    with sessions() as session:
        assert session.scalar(select(func.count()).select_from(Dataset)) == 0


def test_dataset_create_refuses_unknown_label_source(db_url, capsys):
    with pytest.raises(SystemExit):
        main(["dataset", "create", "d", "--mix", "vbt=1", "--steps", "5", "--label-source", "votes"])
    assert "simulator" in capsys.readouterr().err
