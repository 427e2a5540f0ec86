"""An operator's VBT episode in the real cockpit: headless Chromium against `vbt serve`."""

import functools
import re
import time

import pytest
from sqlalchemy import create_engine, text

from vbt_core.data.codec import decode_png


@pytest.fixture
def pages(browser):
    """New pages for one test, all closed after it, pass or fail: a page left open keeps
    rendering the 3D view (software WebGL) and slows every test after it."""
    opened = []

    def new_page():
        page = browser.new_page(viewport={"width": 1100, "height": 750})
        page.set_default_timeout(90_000)
        opened.append(page)
        return page

    yield new_page
    for page in opened:
        if not page.is_closed():
            page.close()


def open_cockpit(new_page, live_server, token, log_in=True):
    """A cockpit page with `token` typed in, and Log in pressed unless `log_in` is False."""
    page = new_page()
    page.goto(live_server.cockpit)
    token_box = page.locator("xpath=//*[normalize-space(text())='Token']/following::input[1]")
    token_box.wait_for()
    type_into(page, token_box, token)
    if log_in:
        page.get_by_role("button", name="Log in").click()
    return page


def type_into(page, box, value):
    """Fill a viser input and let its value leave before the next control: viser sends GUI
    messages at most every 50 ms, keeping only the latest of those waiting, so a click at once
    after could take the value's place (the field then changed on the page but not the server)."""
    box.fill(value)
    page.wait_for_timeout(300)


def rows(live_server, sql, *args):
    """The rows of one query on the server's store; `?` marks each of `args` in turn."""
    parts = sql.split("?")
    named = parts[0] + "".join(f":a{i}{part}" for i, part in enumerate(parts[1:]))
    with engine(live_server.database_url).connect() as connection:
        return [tuple(row) for row in connection.execute(text(named), {f"a{i}": a for i, a in enumerate(args)})]


@functools.cache
def engine(url):
    return create_engine(url)


def wait_for(predicate, timeout=90.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        result = predicate()
        if result:
            return result
        time.sleep(0.2)
    raise AssertionError("timed out")


def press(page, live_server, episode_id, key, times=1):
    """Press a hotkey and wait until its step is stored (one step per press)."""
    for _ in range(times):
        before = rows(live_server, "SELECT num_steps FROM episodes WHERE id = ?", episode_id)[0][0]
        page.keyboard.press(key)
        wait_for(lambda: rows(live_server, "SELECT num_steps FROM episodes WHERE id = ?", episode_id)[0][0] > before)


def start_recording(new_page, live_server, operator, scene=0):
    """A new operator logs in, draws scene `scene` (login draws a random one, where the key
    walks below might not miss or might not grasp) and presses Start: (page, id of the
    episode being recorded)."""
    page = open_cockpit(new_page, live_server, live_server.add_user(operator, "operator"))
    # The login's own scene shown: the controls are all built and the camera images at their
    # size, so no later layout shift moves a button from under the click.
    page.get_by_text("Pick a protocol and press Start.").wait_for()
    type_into(page, field(page, "Seed"), str(scene))
    page.get_by_role("button", name="New scene").click()
    page.get_by_text(f"New scene {scene}.").wait_for()
    page.get_by_role("button", name="Start").click()
    episode_id = wait_for(lambda: rows(live_server, "SELECT e.id FROM episodes e JOIN users u ON u.id = e.operator_id "
                                                    "WHERE u.name = ? AND e.status = 'recording'", operator))[0][0]
    return page, episode_id


def test_vbt_episode_by_keyboard_lands_in_the_store(pages, live_server):
    page, episode_id = start_recording(pages, live_server, "op-browser")
    page.get_by_text("Phase 1 of 3").wait_for()
    page.mouse.click(300, 450)  # focus the 3D view, not a button: Space and Enter would click it
    press(page, live_server, episode_id, "s", 5)  # toward the robot base, clear of the shirt
    press(page, live_server, episode_id, "f", 10)  # down to the table
    press(page, live_server, episode_id, "Space")  # close beside the shirt
    press(page, live_server, episode_id, "r", 3)  # start to lift: a missed grasp
    page.get_by_text("Phase 2 of 3").wait_for()
    press(page, live_server, episode_id, "Space")  # open: the recovery
    page.get_by_text("Phase 3 of 3").wait_for()
    press(page, live_server, episode_id, "Enter")  # terminate
    page.get_by_text("does not conform").first.wait_for()

    status, num_steps = rows(live_server, "SELECT status, num_steps FROM episodes WHERE id = ?", episode_id)[0]
    assert status == "complete" and num_steps == 21
    steps = rows(live_server, 'SELECT "index", gripper, terminate, phase FROM steps WHERE episode_id = ? '
                              'ORDER BY "index"', episode_id)
    assert [s[0] for s in steps] == list(range(21))
    assert steps[15][1] == 1 and steps[19][1] == 0 and steps[20][2] == 1
    assert steps[15][3] == "failure" and steps[19][3] == "recovery" and steps[20][3] == "success"
    events = rows(live_server, "SELECT step, kind FROM key_events WHERE episode_id = ? ORDER BY step", episode_id)
    assert events == [(15, "missed_grasp"), (19, "recovery_open")]
    page.close()


def test_an_open_tab_stops_at_its_next_action_once_its_token_is_revoked(pages, live_server):
    page, episode_id = start_recording(pages, live_server, "op-revoked")
    page.mouse.click(300, 450)
    press(page, live_server, episode_id, "s", 2)
    assert live_server.request("DELETE", "/api/users/op-revoked/token", live_server.admin_token)[0] == 204
    page.keyboard.press("s")
    page.get_by_text("Your token no longer works").wait_for()
    assert page.get_by_text(f"Episode {episode_id} is kept as incomplete").count() == 1
    assert rows(live_server, "SELECT status, num_steps FROM episodes WHERE id = ?", episode_id) == [("incomplete", 2)]
    page.keyboard.press("s")  # and nothing more is recorded
    page.wait_for_timeout(1000)
    assert rows(live_server, "SELECT COUNT(*) FROM steps WHERE episode_id = ?", episode_id) == [(2,)]


# The 3D view in a 1100x750 viewport: left of viser's control panel (x from 765).
VIEW_WIDTH = 760


def view_shares(png: bytes) -> tuple[float, float]:
    """(table, shirt): the shares of the 3D view's pixels that are the table (warm: red over
    blue, not the white floor or its grey grid) and the shirt (blue well over red)."""
    image = decode_png(png)[:, :VIEW_WIDTH].astype(int)
    red, blue = image[..., 0], image[..., 2]
    return float(((red - blue >= 8) & (150 < red) & (red < 250)).mean()), float((blue - red >= 40).mean())


def test_the_first_view_opens_on_the_table_arm_and_shirt(pages, live_server):
    """From a screenshot, not from the pose the server sets: after login (the meshes loaded),
    the table fills a fifth of the 3D view or more and the shirt is in it."""
    page = open_cockpit(pages, live_server, live_server.add_user("op-view", "operator"))
    page.get_by_text("Logged in as").wait_for()
    page.wait_for_timeout(5000)  # the arm's meshes load (software WebGL)
    table, shirt = view_shares(page.screenshot())
    assert table >= 0.2 and shirt >= 0.005, (table, shirt)


# Where the target gizmo's z arrow is drawn at the start of every scene (the arm's home pose)
# seen from scene_view.CAMERA_POSITION in a 1100x750 viewport.
GIZMO_Z_ARROW = (543, 228)


def test_dragging_the_target_gizmo_up_steps_the_arm_up(pages, live_server):
    page, episode_id = start_recording(pages, live_server, "op-gizmo")
    page.wait_for_timeout(5000)  # the arm's meshes load (software WebGL)
    x, y = GIZMO_Z_ARROW
    page.mouse.move(x, y)
    page.mouse.down()
    for i in range(1, 16):
        page.mouse.move(x, y - 4 * i)
        page.wait_for_timeout(50)
    page.mouse.up()  # released: the arm walks to the gizmo in clipped steps (3 cm at most)

    def climbed():
        moves = rows(live_server, "SELECT dx, dy, dz FROM steps WHERE episode_id = ?", episode_id)
        return moves if sum(m[2] for m in moves) > 0.08 else None

    moves = wait_for(climbed)  # the 60 px drag asks for about 11 cm
    assert len(moves) >= 3 and all(dz > 0 and dz > 3 * max(abs(dx), abs(dy)) for dx, dy, dz in moves), moves


def test_two_browsers_get_separate_simulators_and_a_closed_tab_leaves_it_incomplete(pages, live_server):
    token_a = live_server.add_user("op-a2", "operator")
    token_b = live_server.add_user("op-b2", "operator")
    page_a = open_cockpit(pages, live_server, token_a)
    page_b = open_cockpit(pages, live_server, token_b)
    for page in (page_a, page_b):
        page.get_by_text("Logged in as").wait_for()
        page.get_by_role("button", name="Start").click()
    ids = wait_for(lambda: [r[0] for r in rows(live_server, "SELECT id FROM episodes WHERE status = 'recording'")]
                   if len(rows(live_server, "SELECT id FROM episodes WHERE status = 'recording'")) == 2 else None)
    episode_a = rows(live_server, "SELECT e.id FROM episodes e JOIN users u ON u.id = e.operator_id "
                                  "WHERE u.name = 'op-a2'")[0][0]
    assert episode_a in ids
    page_a.mouse.click(300, 450)
    press(page_a, live_server, episode_a, "w", 3)
    counts = dict(rows(live_server, "SELECT id, num_steps FROM episodes WHERE id IN (?, ?)", *ids))
    assert counts[episode_a] == 3 and sum(counts.values()) == 3, "b's simulator did not move"
    page_a.close()
    assert wait_for(lambda: rows(live_server, "SELECT status FROM episodes WHERE id = ?", episode_a)[0][0]
                    == "incomplete")
    page_b.close()


@pytest.mark.parametrize("role", ["labeler", "researcher"])
def test_other_roles_cannot_operate(pages, live_server, role):
    page = open_cockpit(pages, live_server, live_server.add_user(f"not-op-{role}", role))
    page.get_by_text("cannot operate the robot").wait_for()


def stored_moves(live_server, episode_id):
    return rows(live_server, 'SELECT dx, dy, dz, gripper FROM steps WHERE episode_id = ? ORDER BY "index"', episode_id)


def field(page, label):
    return page.locator(f"xpath=//*[normalize-space(text())='{label}']/following::input[1]")


def test_every_control_does_what_it_says(pages, live_server):
    token = live_server.add_user("op-controls", "operator")
    page = open_cockpit(pages, live_server, token)
    page.get_by_role("button", name="Help: the keys [H]").wait_for()  # the last control built: hotkeys are bound
    page.wait_for_timeout(500)
    page.mouse.click(300, 450)
    page.keyboard.press("h")
    page.get_by_text("finish the episode (terminate)").wait_for()  # the keys, over the view
    page.get_by_role("button", name="Close").click()
    page.get_by_text("finish the episode (terminate)").wait_for(state="hidden")
    page.get_by_role("button", name="Start").click()
    first = wait_for(lambda: rows(live_server, "SELECT MAX(id) FROM episodes WHERE status = 'recording'")[0][0])
    page.mouse.click(300, 450)
    for key in "wwsadrf":  # a burst, no waiting between presses
        page.keyboard.press(key)
    moves = wait_for(lambda: (m := stored_moves(live_server, first)) and len(m) == 7 and m)
    assert [tuple(round(v, 3) for v in m[:3]) for m in moves] == [
        (0.03, 0, 0), (0.03, 0, 0), (-0.03, 0, 0), (0, 0.03, 0), (0, -0.03, 0), (0, 0, 0.03), (0, 0, -0.03)]
    page.get_by_role("button", name="Discard").click()
    wait_for(lambda: rows(live_server, "SELECT status FROM episodes WHERE id = ?", first)[0][0] == "discarded")

    type_into(page, field(page, "Seed"), "1")
    page.get_by_role("button", name="New scene").click()
    page.get_by_text("New scene 1.").wait_for()
    page.get_by_role("button", name="Start").click()
    second = wait_for(lambda: rows(live_server, "SELECT MAX(id) FROM episodes WHERE status = 'recording'")[0][0])
    page.mouse.click(300, 450)
    press(page, live_server, second, "w", 3)
    press(page, live_server, second, "f", 10)
    press(page, live_server, second, "Space")
    press(page, live_server, second, "r", 6)  # a real grasp: the lift meter shows it
    page.get_by_text("lift 92%").wait_for()
    thumb = page.locator("xpath=//*[normalize-space(text())='Step size (m)']/following::*[@role='slider'][1]")
    thumb.focus()
    for _ in range(4):  # 0.03 -> 0.01 in steps of 5 mm
        thumb.press("ArrowLeft")
    page.wait_for_timeout(500)
    page.mouse.click(300, 450)
    press(page, live_server, second, "s")
    assert round(stored_moves(live_server, second)[-1][0], 3) == -0.01, "the step slider sets the step"
    page.get_by_role("button", name="Finish (Enter)").click()
    wait_for(lambda: rows(live_server, "SELECT status FROM episodes WHERE id = ?", second)[0][0] == "complete")
    page.get_by_text(re.compile(r"Yours today: 1 saved, [01] of them conforming")).wait_for()

    page.get_by_role("button", name="Random scene").click()
    drawn = page.get_by_text(re.compile(r"New scene \d+\. Pick"))
    drawn.wait_for()
    assert re.search(r"New scene (\d+)\.", drawn.text_content()).group(1) != "1"
    page.get_by_role("button", name="Start").click()
    third = wait_for(lambda: rows(live_server, "SELECT MAX(id) FROM episodes WHERE status = 'recording'")[0][0])
    page.mouse.click(300, 450)
    press(page, live_server, third, "a", 2)
    page.close()  # the tab goes away: the episode is kept as incomplete
    wait_for(lambda: rows(live_server, "SELECT status FROM episodes WHERE id = ?", third)[0][0] == "incomplete")

    page = open_cockpit(pages, live_server, token)
    page.get_by_text("1 incomplete episode(s) of yours").wait_for()
    page.locator("xpath=//*[normalize-space(text())='Incomplete episode']/following::input[1]").click()
    page.get_by_role("option", name=str(third)).click()
    page.get_by_role("button", name="Resume").click()
    page.get_by_text(f"Resumed episode {third} at step 2.").wait_for()
    page.mouse.click(300, 450)
    press(page, live_server, third, "d")
    # the slider was left at 1 cm in the closed tab; a new tab starts at 3 cm
    assert [round(m[1], 3) for m in stored_moves(live_server, third)] == [0.01, 0.01, -0.03]


@pytest.fixture
def quick_sweep_server(tmp_path, monkeypatch):
    """A server that sweeps recordings silent for 2 s (every 0.5 s)."""
    from tests.conftest import start_server

    monkeypatch.setenv("VBT_RECORDING_TIMEOUT_S", "2")
    server = start_server(tmp_path, "--no-worker")
    yield server
    server.stop()


def test_serve_sweeps_a_dead_writers_episode_while_its_tabs_keep_theirs(pages, quick_sweep_server):
    from app.db.migrate import open_store
    from app.db.recorder import EpisodeRecorder
    from tests.app.db.store_helpers import SIM_CONFIG, synthetic_obs

    server = quick_sweep_server
    sessions = open_store(server.database_url)
    orphan = EpisodeRecorder(sessions, "scripted").start("vbt", 0, SIM_CONFIG, synthetic_obs(0, 0))  # then silent
    sessions.kw["bind"].dispose()
    page, episode_id = start_recording(pages, server, "op-thinking")
    wait_for(lambda: rows(server, "SELECT status FROM episodes WHERE id = ?", orphan)[0][0] == "incomplete", 30)
    time.sleep(3)  # the operator thinks for longer than the timeout: the tab's heartbeat keeps it
    assert rows(server, "SELECT status FROM episodes WHERE id = ?", episode_id)[0][0] == "recording"
    page.mouse.click(300, 450)
    press(page, server, episode_id, "f")


def test_one_user_opens_at_most_the_tab_cap(pages, live_server):
    """Three tabs press Log in at once (each tab's simulator takes a while to start): two get in."""
    token = live_server.add_user("op-tabs", "operator")
    tabs = [open_cockpit(pages, live_server, token, log_in=False) for _ in range(3)]
    for page in tabs:
        page.get_by_role("button", name="Log in").click()
    refused = wait_for(lambda: [p for p in tabs if p.get_by_text("You have 2 cockpit tab(s) open already").count()])
    assert len(refused) == 1
    third = refused[0]
    first, second = (p for p in tabs if p is not third)
    for page in (first, second):
        page.get_by_text("Logged in as").wait_for()
    first.close()
    third.wait_for_timeout(1000)  # the server hears the tab close
    third.get_by_role("button", name="Log in").click()
    third.get_by_text("Logged in as").wait_for()
