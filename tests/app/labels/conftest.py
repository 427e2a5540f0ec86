"""The live server's database, opened from the test process to record episodes fast."""

from __future__ import annotations

import pytest
from label_helpers import Store


@pytest.fixture(scope="module")
def store(live_server):
    opened = Store(live_server.database_url)
    yield opened
    opened.close()
