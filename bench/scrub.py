"""`vbt bench scrub`: the episode browser scrubbing a 100-step episode in headless Chromium
against a real `vbt serve` on loopback. Prints JSON: the time from an arrow key to the next
frame shown (both cameras), stepping forward over frames not seen yet and back over ones seen,
and how many frame requests reached the server. Fails unless each frame was fetched once.

The episode is bench/store.py's (real 96x96 simulator frames, replayed into the store)."""

from __future__ import annotations

import json
import runpy
import tempfile
import urllib.request
from pathlib import Path

import numpy as np
from playwright.sync_api import sync_playwright

from app.db.migrate import open_store
from vbt_core.sim import SimConfig

BENCH = Path(__file__).parent
STORE_BENCH = runpy.run_path(str(BENCH / "store.py"))
SERVE = runpy.run_path(str(BENCH / "export.py"))["serve"]
STEPS = STORE_BENCH["EPISODE_STEPS"]
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking"]

# In the page: the time of each arrow key, and of the frame it asked for being shown.
TIMER = """
window.scrub = [];
document.addEventListener('keydown', () => window.scrub.push({pressed: performance.now()}), true);
new MutationObserver(() => {
  const last = window.scrub[window.scrub.length - 1];
  if (last && !last.shown) last.shown = performance.now();
}).observe(document.querySelector('#v-wrist'), {attributes: true, attributeFilter: ['data-step']});
"""


def scrub(page, key: str, expected: list[int]) -> list[float]:
    page.evaluate("window.scrub = []")
    for step in expected:
        page.keyboard.press(key)
        page.wait_for_selector(f"#v-wrist[data-step='{step}']")
    return [s["shown"] - s["pressed"] for s in page.evaluate("window.scrub")]


def stats(ms: list[float]) -> dict:
    return {"p50_ms": round(float(np.percentile(ms, 50)), 1), "p95_ms": round(float(np.percentile(ms, 95)), 1),
            "max_ms": round(float(max(ms)), 1)}


def main() -> None:
    root = Path(tempfile.mkdtemp(prefix="vbt-bench-scrub-"))
    (root / "vbt-data").mkdir()
    config = SimConfig()
    observations, states, _ = STORE_BENCH["simulate"](config, seeds=1, steps=30)
    sessions = open_store(f"sqlite:///{root / 'vbt-data' / 'vbt.db'}")
    STORE_BENCH["record"](sessions, config, observations, states, STEPS)
    sessions.kw["bind"].dispose()
    process, api = SERVE(root)
    try:
        admin = (root / "vbt-data" / "admin-token").read_text().strip()
        request = urllib.request.Request(api + "/api/users", data=json.dumps({"name": "bench", "role": "researcher"}).encode(),
                                         headers={"Authorization": f"Bearer {admin}", "Content-Type": "application/json"})
        token = json.loads(urllib.request.urlopen(request).read())["token"]
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1300, "height": 1000})
            page.goto(api + "/episodes.html")
            page.evaluate(f"localStorage.setItem('vbt-token', '{token}')")
            requests: list[str] = []
            page.on("request", lambda r: requests.append(r.url) if "/frames/" in r.url else None)
            page.goto(api + "/episodes.html?episode=1")
            page.wait_for_selector("#v-wrist[data-step='0']")
            page.click("#v-summary")
            page.evaluate(TIMER)
            forward = scrub(page, "ArrowRight", list(range(1, STEPS + 1)))
            back = scrub(page, "ArrowLeft", list(range(STEPS - 1, -1, -1)))
            browser.close()
    finally:
        process.terminate()
        process.wait(timeout=30)
    assert len(forward) == STEPS and len(back) == STEPS
    frames = 2 * (STEPS + 1)
    assert len(requests) == len(set(requests)) == frames, f"each frame fetched once ({len(requests)} for {frames})"
    print(json.dumps({"episode_steps": STEPS, "frame_requests": len(requests), "frames": frames,
                      "next_frame_new": stats(forward), "next_frame_seen": stats(back), "goal_ms": 100}))


if __name__ == "__main__":
    main()
