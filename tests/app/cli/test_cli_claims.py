"""What the README says the command line does, run as a user runs it: `vbt users add|list`,
`vbt collect --seed`, `vbt episodes --status`; tokens are stored only as hashes."""

from __future__ import annotations

import json

import pytest

from sqlalchemy import select, text
from store_helpers import SIM_CONFIG, record_synthetic, synthetic_obs

from app.auth import authenticate, hash_token
from app.cli import main
from app.db.migrate import open_store
from app.db.models import Episode, User
from app.db.recorder import EpisodeRecorder


def run(capsys, *argv: str) -> tuple[int, str]:
    code = main(list(argv))
    return code, capsys.readouterr().out


def test_users_add_prints_a_token_that_is_stored_only_as_its_hash(db_url, capsys):
    code, out = run(capsys, "users", "add", "ada", "--role", "labeler")
    token = out.strip().splitlines()[-1]
    assert code == 0 and len(token) >= 32
    run(capsys, "users", "add", "bob", "--role", "researcher")
    _, listing = run(capsys, "users", "list")
    assert [line.split()[1:] for line in listing.strip().splitlines()] == [["ada", "labeler"], ["bob", "researcher"]]
    sessions = open_store(db_url)
    with sessions() as session:
        assert authenticate(session, token).name == "ada"
        assert authenticate(session, token[:-1] + ("a" if token[-1] != "a" else "b")) is None
        assert session.scalar(select(User.token_hash).where(User.name == "ada")) == hash_token(token)
        dump = str(session.execute(text("SELECT * FROM users")).all())
    assert token not in dump and token not in listing


def test_collect_seed_names_the_scenes_else_they_are_random_and_episodes_status_filters(db_url, capsys):
    code, out = run(capsys, "collect", "--protocol", "success", "--episodes", "2", "--seed", "40",
                    "--image-size", "16")
    assert code == 0 and "stored 2 success episodes" in out
    sessions = open_store(db_url)
    recorder = EpisodeRecorder(sessions, "scripted")
    recorder.start("vbt", 7, SIM_CONFIG, synthetic_obs(7, 0))
    recorder.interrupt()  # an episode left incomplete
    record_synthetic(sessions, "vbt", 3, seed=8)
    with sessions() as session:
        seeds = session.scalars(select(Episode.seed).where(Episode.protocol == "success").order_by(Episode.id)).all()
    assert seeds == [40, 41]
    _, out = run(capsys, "episodes", "--status", "incomplete", "--json")
    assert [(e["seed"], e["status"]) for e in json.loads(out)] == [(7, "incomplete")]
    _, out = run(capsys, "episodes", "--status", "complete", "--json")
    assert sorted(e["seed"] for e in json.loads(out)) == [8, 40, 41]
    run(capsys, "collect", "--protocol", "success", "--episodes", "2", "--image-size", "16")
    _, out = run(capsys, "episodes", "--status", "complete", "--json")
    drawn = sorted(e["seed"] for e in json.loads(out))[3:]
    assert len(set(drawn)) == 2 and all(1000 <= seed < 2**31 for seed in drawn), \
        f"without --seed, random scenes (0, 1, ... would tell a labeler the scripted operator made them): {drawn}"


def test_the_systems_accounts_are_marked_and_their_names_reserved(db_url, capsys):
    code, _ = run(capsys, "collect", "--protocol", "success", "--episodes", "1")
    assert code == 0
    sessions = open_store(db_url)
    with sessions() as session:
        scripted = session.scalar(select(User).where(User.name == "scripted"))
        assert scripted.system and scripted.token_hash is None
    for name in ("scripted", "evaluator"):
        with pytest.raises(SystemExit, match="reserved for the system's own account"):
            main(["users", "add", name, "--role", "operator"])
    run(capsys, "users", "add", "ada", "--role", "operator")
    with sessions() as session, pytest.raises(ValueError, match="a person's account"):
        with session.begin():
            session.execute(text("UPDATE users SET name = 'evaluator' WHERE name = 'ada'"))
        EpisodeRecorder(sessions, "evaluator").start("success", 0, SIM_CONFIG, synthetic_obs(0, 0))


def test_users_rotate_and_revoke_from_the_shell(db_url, capsys):
    _, out = run(capsys, "users", "add", "ida", "--role", "operator")
    old = out.strip().splitlines()[-1]
    _, out = run(capsys, "users", "rotate", "ida")
    new = out.strip().splitlines()[-1]
    sessions = open_store(db_url)
    with sessions() as session:
        assert authenticate(session, old) is None and authenticate(session, new).name == "ida"
    run(capsys, "users", "revoke", "ida")
    with sessions() as session:
        assert authenticate(session, new) is None
    _, listing = run(capsys, "users", "list")
    assert "ida" in listing and "(revoked)" in listing
    with pytest.raises(SystemExit, match="vbt users rotate: user 'nobody': not found"):
        main(["users", "rotate", "nobody"])


def test_collect_stores_each_vbt_episodes_miss_mode_and_refuses_a_bad_mix(db_url, capsys):
    with pytest.raises(SystemExit, match="vbt collect: miss_mix: unknown modes \\['early'\\]"):
        main(["collect", "--protocol", "vbt", "--episodes", "1", "--miss-mix", "early=1"])
    code, _ = run(capsys, "collect", "--protocol", "vbt", "--episodes", "2", "--miss-mix", "near=1",
                  "--image-size", "16")
    assert code == 0
    run(capsys, "collect", "--protocol", "success", "--episodes", "1", "--image-size", "16")
    _, out = run(capsys, "episodes", "--json")
    assert sorted((e["protocol"], e["miss_mode"]) for e in json.loads(out)) == [
        ("success", None), ("vbt", "near"), ("vbt", "near")]
