"""One real store for the export tests (store.py), copied for each test module that writes to it."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from app.db.migrate import open_store
from tests.app.export.store import build_store


@pytest.fixture(scope="package")
def built_store(tmp_path_factory) -> Path:
    data_dir = tmp_path_factory.mktemp("export-store") / "vbt-data"
    build_store(data_dir)
    return data_dir


@pytest.fixture(scope="module")
def store_root(built_store, tmp_path_factory) -> Path:
    """A root holding a copy of the store as `vbt-data/`, where `vbt serve` and `vbt` find it."""
    root = tmp_path_factory.mktemp("export")
    shutil.copytree(built_store, root / "vbt-data")
    return root


@pytest.fixture(scope="module")
def sessions(store_root):
    factory = open_store(f"sqlite:///{store_root / 'vbt-data' / 'vbt.db'}")
    yield factory
    factory.kw["bind"].dispose()
