"""The data folder is made private even when it exists already (a Docker volume comes 0755)."""

import stat

from app.db.engine import private_dir


def test_an_existing_open_folder_is_made_0700(tmp_path):
    folder = tmp_path / "vbt-data"
    folder.mkdir(mode=0o755)
    folder.chmod(0o755)
    assert private_dir(folder) == folder
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700
