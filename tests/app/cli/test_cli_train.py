"""`vbt train` on a small stored dataset registers its checkpoint as a worker's train job
does, so the research API (and with it the research page and evaluation) sees it; its flags
are TrainConfig's fields."""

from __future__ import annotations

from store_helpers import record_synthetic

from app.cli import main
from app.db.jobs import list_checkpoints
from app.db.migrate import open_store
from tests.conftest import new_database, start_server
from vbt_core.learn import load_model


def test_a_model_trained_from_the_shell_is_a_registered_checkpoint(tmp_path, monkeypatch, capsys):
    data_dir = tmp_path / "vbt-data"  # where start_server looks
    monkeypatch.setenv("VBT_DATA_DIR", str(data_dir))
    monkeypatch.setenv("VBT_DATABASE_URL", new_database(data_dir))
    sessions = open_store()
    for seed in range(4):
        record_synthetic(sessions, "vbt", 10, seed)
    assert main(["dataset", "create", "d", "--mix", "vbt=1", "--steps", "30"]) == 0
    assert main(["train", "--dataset", "d", "--algo", "bc", "--steps", "2", "--batch-size", "8", "--lr", "0.001"]) == 0
    with sessions() as session:
        [checkpoint] = list_checkpoints(session)
    assert (checkpoint.job_id, checkpoint.dataset, checkpoint.dataset_version, checkpoint.algo, checkpoint.step) \
        == (None, "d", 1, "bc", 2)
    assert f"checkpoint {checkpoint.id} (step 2)" in capsys.readouterr().out
    assert load_model(checkpoint.path).config.lr == 0.001  # a flag made from TrainConfig's fields

    server = start_server(tmp_path, "--no-worker")
    try:
        status, listed = server.request("GET", "/api/checkpoints", server.add_user("rita", "researcher"))
    finally:
        server.stop()
    assert status == 200 and [(c["id"], c["job_id"], c["algo"]) for c in listed] == [(checkpoint.id, None, "bc")]
