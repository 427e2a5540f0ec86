"""Every list endpoint is paginated: `limit` and `offset` pick a page, X-Total-Count says how
many there are, and a page past the end is empty, not an error."""

import json
import urllib.request

import pytest

LISTS = ["/api/users", "/api/datasets", "/api/checkpoints", "/api/jobs", "/api/episodes", "/api/labels/disagreements"]


def get(live_server, path):
    request = urllib.request.Request(live_server.api + path, headers={"Authorization": f"Bearer {live_server.admin_token}"})
    with urllib.request.urlopen(request, timeout=30) as response:
        return json.loads(response.read()), int(response.headers["X-Total-Count"])


@pytest.mark.parametrize("path", LISTS)
def test_lists_come_in_pages_with_a_total(live_server, path):
    for i in range(3):
        live_server.add_user(f"pager{i}-{path.rsplit('/', 1)[-1]}", "labeler")
    everything, total = get(live_server, path)
    assert total == len(everything)
    if path == "/api/users":
        assert total >= 4
        page, again = get(live_server, f"{path}?limit=2&offset=1")
        assert page == everything[1:3] and again == total
    past, again = get(live_server, f"{path}?limit=5&offset={total + 10}")
    assert past == [] and again == total
    assert live_server.request("GET", f"{path}?limit=0", live_server.admin_token)[0] == 422
    assert live_server.request("GET", f"{path}?offset=-1", live_server.admin_token)[0] == 422
