"""Tokens and roles against a real `vbt serve`: health that tells only readers more, bodies
bounded before auth, 401 without a token, 403 for the wrong role, users created by the admin
(API) and from the shell (CLI)."""

import http.client
import socket
import stat
import urllib.parse

import numpy as np

from app.db.flags import flag_episode
from app.db.migrate import open_store
from app.db.models import LabelRequest, Vote
from app.db.queries import get_or_create_user
from app.db.recorder import EpisodeRecorder
from tests.conftest import TEST_STORE
from vbt_core.contract import Action
from vbt_core.protocols.runner import StepRecord


def test_first_start_wrote_the_admin_token_privately_until_its_first_use(live_server):
    path = live_server.data_dir / "admin-token"
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert stat.S_IMODE(live_server.data_dir.stat().st_mode) == 0o700, "the store is no other local user's"
    for name in ("vbt.db", "vbt.db-wal") if TEST_STORE == "sqlite" else ():
        assert stat.S_IMODE((live_server.data_dir / name).stat().st_mode) == 0o600, name
    status, me = live_server.request("GET", "/api/users/me", live_server.admin_token)
    assert status == 200 and me["name"] == "admin" and me["role"] == "admin"
    assert not path.exists(), "the token's first use removes the file: it lives only where the admin keeps it"


def test_health_is_open_and_tells_only_readers_more(live_server):
    assert live_server.request("GET", "/api/health") == (200, {"status": "ok"})
    labeler = live_server.add_user("lab-health", "labeler")
    assert live_server.request("GET", "/api/health", labeler) == (200, {"status": "ok"}), "no job ids for labelers"
    status, body = live_server.request("GET", "/api/health", live_server.add_user("res-health", "researcher"))
    assert status == 200 and (body["status"], body["database"], body["queued"]) == ("ok", TEST_STORE, 0)
    assert body["workers"] == [] and body["unserved"] == []


def _resident_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith("VmRSS")) / 1024


def _post_unauthenticated(live_server, send) -> tuple[int, bytes]:
    """(status, body) of a POST with no token whose headers and body `send` writes."""
    url = urllib.parse.urlsplit(live_server.api)
    connection = http.client.HTTPConnection(url.hostname, url.port, timeout=30)
    connection.putrequest("POST", "/api/labels/abc/vote")
    try:
        send(connection)
    except (BrokenPipeError, ConnectionResetError, socket.timeout):
        pass  # the server answered and closed before the body was through
    response = connection.getresponse()
    answer = response.status, response.read()
    connection.close()
    return answer


def test_oversized_bodies_are_refused_before_they_are_read(live_server):
    """413, not 401, and the server holds none of it: a 150 MB Content-Length with 1 MB sent,
    and a chunked body with no length past the 1 MiB default."""
    before = _resident_mb(live_server.process.pid)

    def declared(connection):
        connection.putheader("Content-Type", "application/json")
        connection.putheader("Content-Length", str(150_000_000))
        connection.endheaders()
        connection.send(b" " * 1_000_000)

    def chunked(connection):
        connection.putheader("Content-Type", "application/json")
        connection.putheader("Transfer-Encoding", "chunked")
        connection.endheaders()
        chunk = b" " * 65536
        for _ in range(48):  # 3 MiB
            connection.send(b"%x\r\n%s\r\n" % (len(chunk), chunk))
        connection.send(b"0\r\n\r\n")

    for send in (declared, chunked):
        status, body = _post_unauthenticated(live_server, send)
        assert status == 413 and b"VBT_MAX_BODY_BYTES" in body, (send.__name__, status, body)
    assert _resident_mb(live_server.process.pid) - before < 30
    assert live_server.request("POST", "/api/labels/abc/vote", None, {"success": True})[0] == 401, "small bodies pass"


def test_requests_without_or_with_a_bad_token_are_refused(live_server):
    for path in ("/api/users/me", "/api/users", "/api/episodes"):
        assert live_server.request("GET", path)[0] == 401
        assert live_server.request("GET", path, "not-a-token")[0] == 401


def test_roles_see_only_what_they_need(live_server):
    labeler = live_server.add_user("lab-a", "labeler")
    operator = live_server.add_user("op-a", "operator")
    researcher = live_server.add_user("res-a", "researcher")
    assert live_server.request("GET", "/api/users", labeler)[0] == 403
    assert live_server.request("POST", "/api/users", operator, {"name": "x", "role": "admin"})[0] == 403
    assert live_server.request("GET", "/api/episodes", labeler)[0] == 403, "labelers are blinded"
    assert live_server.request("GET", "/api/episodes", researcher)[0] == 200
    assert live_server.request("GET", "/api/episodes", operator)[0] == 200


def test_bad_user_bodies_name_the_field(live_server):
    status, body = live_server.request("POST", "/api/users", live_server.admin_token, {"name": "z", "role": "boss"})
    assert status == 422 and body["errors"][0]["loc"][-1] == "role" and "role" in body["detail"]
    status, _ = live_server.request("POST", "/api/users", live_server.admin_token, {"name": "dup", "role": "operator"})
    assert status == 201
    status, body = live_server.request("POST", "/api/users", live_server.admin_token, {"name": "dup", "role": "operator"})
    assert status == 409 and "name" in body["detail"]


def test_cli_adds_a_user_and_prints_the_token_last(live_server):
    result = live_server.vbt("users", "add", "cli-op", "--role", "operator")
    assert result.returncode == 0, result.stderr
    token = result.stdout.strip().splitlines()[-1]
    status, me = live_server.request("GET", "/api/users/me", token)
    assert status == 200 and me["name"] == "cli-op" and me["role"] == "operator"
    result = live_server.vbt("users", "add", "cli-op", "--role", "operator")
    assert result.returncode != 0 and "already exists" in result.stderr


def record_for(live_server, operator: str) -> int:
    """A one-step episode of `operator`, written straight into the server's store."""
    frame = {"wrist": np.zeros((16, 16, 3), np.uint8), "overhead": np.zeros((16, 16, 3), np.uint8),
             "ee_pos": np.zeros(3, np.float32), "gripper_closed": 0}
    recorder = EpisodeRecorder(open_store(live_server.database_url), operator)
    episode_id = recorder.start("vbt", 0, {"image_height": 16, "image_width": 16}, frame)
    recorder.record(StepRecord(0, Action(terminate=1), frame, -0.01, True, False, {}, "failure", (), np.zeros(3)))
    recorder.finish("complete", success=False, lift_fraction=0.0)
    return episode_id


def test_operators_see_their_own_episodes_only(live_server):
    result = live_server.vbt("collect", "--protocol", "success", "--episodes", "1", "--seed", "0", "--image-size", "32")
    assert result.returncode == 0, result.stderr
    operator = live_server.add_user("op-b", "operator")
    assert live_server.request("GET", "/api/episodes", operator)[1] == []
    mine, theirs = record_for(live_server, "op-b"), record_for(live_server, "op-c")
    status, seen = live_server.request("GET", "/api/episodes", operator)
    assert status == 200 and [(e["id"], e["operator"]) for e in seen] == [(mine, "op-b")]
    assert live_server.request("GET", f"/api/episodes/{mine}", operator)[0] == 200
    assert live_server.request("GET", f"/api/episodes/{theirs}", operator)[0] == 404
    status, episodes = live_server.request("GET", "/api/episodes", live_server.admin_token)
    assert status == 200 and [e["operator"] for e in episodes] == ["scripted", "op-b", "op-c"]
    assert live_server.request("GET", f"/api/episodes/{episodes[0]['id']}", operator)[0] == 404
    assert live_server.request("GET", "/api/episodes?operator=op-c", operator)[1] == [], "no one else's by name"
    assert live_server.request("GET", "/api/episodes?operator=op-b", operator)[1] == seen


def test_flags_filter_episodes_and_operators_never_see_the_ones_that_read_votes(live_server):
    operator = live_server.add_user("op-f", "operator")
    mine = record_for(live_server, "op-f")  # a VBT episode ended at once, failed: it conforms to nothing
    sessions = open_store(live_server.database_url)
    with sessions.begin() as session:  # three labelers call it a success, against the simulator
        session.add(LabelRequest(episode_id=mine, num_votes=3))
        session.add_all(Vote(episode_id=mine, labeler_id=get_or_create_user(session, f"lab-f{i}", "labeler").id,
                             slot=i + 1, success=True) for i in range(3))
        flag_episode(session, mine)
    admin = live_server.admin_token
    flagged = {e["id"]: [f["name"] for f in e["flags"]] for e in live_server.request("GET", "/api/episodes", admin)[1]}
    assert flagged[mine] == ["conformance", "operator_vs_sim", "label_vs_sim"]
    assert [f["name"] for f in live_server.request("GET", f"/api/episodes/{mine}", operator)[1]["flags"]] == \
        ["conformance", "operator_vs_sim"], "the majority's flag is the researchers'"
    assert [e["id"] for e in live_server.request("GET", "/api/episodes?flag=label_vs_sim", admin)[1]] == [mine]
    assert live_server.request("GET", "/api/episodes?flag=label_vs_sim", operator)[0] == 403
    assert [e["id"] for e in live_server.request("GET", "/api/episodes?flag=conformance", operator)[1]] == [mine]
    assert live_server.request("GET", "/api/episodes?flag=idle", operator)[1] == []
    assert live_server.request("GET", "/api/episodes?flag=wobble", admin)[0] == 422


def test_by_default_only_labelers_vote(live_server):
    operator = live_server.add_user("vote-op", "operator")
    status, body = live_server.request("GET", "/api/labels/next", operator)
    assert status == 403 and "VBT_OPERATORS_VOTE" in body["detail"]
    assert live_server.request("GET", "/api/labels/next", live_server.add_user("vote-lab", "labeler"))[0] == 200


def test_admins_rotate_and_revoke_tokens_refused_from_the_next_request(live_server):
    old = live_server.add_user("rota", "operator")
    assert live_server.request("GET", "/api/users/me", old)[0] == 200
    status, body = live_server.request("POST", "/api/users/rota/token", live_server.admin_token)
    assert status == 200 and body["name"] == "rota" and body["token"] != old
    assert live_server.request("GET", "/api/users/me", old)[0] == 401, "the old token is dead at once"
    new = body["token"]
    assert live_server.request("GET", "/api/users/me", new)[1]["active"] is True
    assert live_server.request("POST", "/api/users/rota/token", new)[0] == 403, "only admins rotate"
    assert live_server.request("DELETE", "/api/users/rota/token", live_server.admin_token)[0] == 204
    assert live_server.request("GET", "/api/users/me", new)[0] == 401
    listed = {u["name"]: u["active"] for u in live_server.request("GET", "/api/users", live_server.admin_token)[1]}
    assert listed["rota"] is False and listed["admin"] is True
    assert live_server.request("DELETE", "/api/users/nobody/token", live_server.admin_token)[0] == 404
    status, body = live_server.request("DELETE", "/api/users/admin/token", live_server.admin_token)
    assert status == 409 and "lock yourself out" in body["detail"]


def test_the_audit_trail_records_who_changed_users_and_withdrew_work(live_server):
    researcher = live_server.add_user("aud-res", "researcher")
    live_server.add_user("aud-op", "operator")
    assert live_server.request("POST", "/api/users/aud-op/token", live_server.admin_token)[0] == 200
    assert live_server.request("DELETE", "/api/users/aud-op/token", live_server.admin_token)[0] == 204
    assert live_server.request("DELETE", "/api/users/nobody/token", live_server.admin_token)[0] == 404
    assert live_server.vbt("users", "add", "aud-cli", "--role", "labeler").returncode == 0
    status, trail = live_server.request("GET", "/api/audit?limit=500", live_server.admin_token)
    assert status == 200
    mine = [(e["actor"], e["action"], e["target"]) for e in trail if e["target"].startswith("aud-")]
    assert mine == [(None, "user_created", "aud-cli"), ("admin", "token_revoked", "aud-op"),
                    ("admin", "token_rotated", "aud-op"), ("admin", "user_created", "aud-op"),
                    ("admin", "user_created", "aud-res")], "newest first; the refused revoke left nothing"
    assert next(e for e in trail if e["target"] == "aud-res")["detail"] == {"role": "researcher"}
    assert [e["id"] for e in trail] == sorted((e["id"] for e in trail), reverse=True)
    page = live_server.request("GET", f"/api/audit?before={trail[1]['id']}&action=user_created", live_server.admin_token)[1]
    assert page and all(e["id"] < trail[1]["id"] and e["action"] == "user_created" for e in page)
    assert live_server.request("GET", "/api/audit", researcher)[0] == 403, "admins only"
    status, body = live_server.request("GET", "/api/audit?action=deleted_everything", live_server.admin_token)
    assert status == 422 and body["errors"][0]["loc"][-1] == "action"
