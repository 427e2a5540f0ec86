"""One study per folder: while one `vbt reproduce` holds a study's folder, a second is refused
before it touches anything, naming the folder."""

from __future__ import annotations

import fcntl

import pytest

from app.services.reproduce import Study
from tests.conftest import new_database
from vbt_core.study import SCALES


def test_a_second_study_on_a_busy_folder_is_refused(tmp_path):
    out = tmp_path / "study"
    study = Study(new_database(tmp_path), tmp_path, SCALES["smoke"], out)
    with (out / "lock").open("w") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)  # as a running study holds it
        with pytest.raises(ValueError, match=f"another vbt reproduce is running in {out}"):
            study.run()
    assert not (out / "state.json").exists(), "nothing was started"
