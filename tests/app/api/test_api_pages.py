"""Every list endpoint is paginated: `limit` and `offset` pick a page, X-Total-Count says how
many there are, and a page past the end is empty, not an error. The lists that can hold
anything here (users, episodes, jobs, datasets) hold several, so a page must be the right
slice of them."""

import json
import urllib.request

import pytest

from app.db.datasets import create_dataset
from app.db.jobs import create_job
from app.db.migrate import open_store
from tests.app.labels.label_helpers import record
from tests.conftest import start_server

LISTS = ["/api/users", "/api/datasets", "/api/checkpoints", "/api/jobs", "/api/episodes", "/api/labels/disagreements",
         "/api/research/datasets/pages0/episodes", "/api/datasets/pages0"]
FILLED = {"/api/users", "/api/episodes", "/api/jobs", "/api/datasets", "/api/research/datasets/pages0/episodes",
          "/api/datasets/pages0"}


@pytest.fixture(scope="module")
def live_server(tmp_path_factory):
    """A server with no worker (the jobs stay queued) and four users, episodes, jobs and datasets."""
    server = start_server(tmp_path_factory.mktemp("pages"), "--no-worker")
    for i in range(3):
        server.add_user(f"pager{i}", "labeler")
    sessions = open_store(server.database_url)
    for _ in range(4):
        record(sessions)
    with sessions.begin() as session:
        for i in range(4):
            create_job(session, "train", {"dataset": f"pages{i}"})
            create_dataset(session, f"pages{i}", {"vbt": 1.0}, 24)  # all four episodes
    sessions.kw["bind"].dispose()
    yield server
    server.stop()


def get(live_server, path):
    request = urllib.request.Request(live_server.api + path, headers={"Authorization": f"Bearer {live_server.admin_token}"})
    with urllib.request.urlopen(request, timeout=30) as response:
        body = json.loads(response.read())
        # one dataset version pages its episodes
        return body["episodes"] if isinstance(body, dict) else body, int(response.headers["X-Total-Count"])


@pytest.mark.parametrize("path", LISTS)
def test_lists_come_in_pages_with_a_total(live_server, path):
    everything, total = get(live_server, path)
    assert total == len(everything)
    if path in FILLED:
        assert total >= 4
        page, again = get(live_server, f"{path}?limit=2&offset=1")
        assert page == everything[1:3] and again == total
    past, again = get(live_server, f"{path}?limit=5&offset={total + 10}")
    assert past == [] and again == total
    assert live_server.request("GET", f"{path}?limit=0", live_server.admin_token)[0] == 422
    assert live_server.request("GET", f"{path}?offset=-1", live_server.admin_token)[0] == 422
