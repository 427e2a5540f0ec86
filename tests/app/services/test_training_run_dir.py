"""Run directories: one per run, so that no run resumes, or prunes, another's checkpoints."""

from pathlib import Path

from app.services.training import run_dir, train_config


def name(**values) -> str:
    return run_dir(Path("/data"), "first", 1, train_config({"algo": "iql", "preset": "small", **values})).name


def test_a_default_run_has_a_plain_name():
    assert name() == "first-v1-iql-small-s0"


def test_another_length_is_another_run():
    # A 30,000-step run in the 10,000-step run's directory once resumed it and pruned the
    # checkpoint the shorter run had registered.
    assert name(steps=30_000) != name()
    assert name(steps=30_000, beta=3) not in {name(beta=3), name(steps=30_000)}


def test_intervals_do_not_name_a_run():
    # Changing them on resume does not change what is learned (RESUMABLE_FIELDS).
    assert name(log_every=7, checkpoint_every=50, keep_checkpoints=5) == name()
