"""One real store for the export tests (store.py), copied for each test module that writes to it."""

from __future__ import annotations

from pathlib import Path

import pytest

from app.db.migrate import open_store
from tests.app.export.store import build_store
from tests.conftest import copy_data_folder, new_database


@pytest.fixture(scope="package")
def built_store(tmp_path_factory) -> Path:
    data_dir = tmp_path_factory.mktemp("export-store") / "vbt-data"
    build_store(data_dir)
    return data_dir


@pytest.fixture(scope="module")
def store_root(built_store, tmp_path_factory) -> Path:
    """A root holding a copy of the store as `vbt-data/`, where `vbt serve` and `vbt` find it."""
    root = tmp_path_factory.mktemp("export")
    copy_data_folder(built_store, root / "vbt-data")
    return root


@pytest.fixture(scope="module")
def sessions(store_root):
    factory = open_store(new_database(store_root / "vbt-data"))
    yield factory
    factory.kw["bind"].dispose()
