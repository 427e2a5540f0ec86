"""kill -9 of a recording process: the database stays consistent, every step the process
finished is there with its frame, and the next start after its heartbeat goes stale marks the
episode incomplete."""

from __future__ import annotations

import signal
import sqlite3
import subprocess
import sys
import textwrap
import time

from sqlalchemy import func, select

from app.db.loading import load_episodes
from app.db.migrate import open_store
from app.db.models import Episode, Frame, Step

CHILD = textwrap.dedent("""
    import sys
    import numpy as np
    from app.db.migrate import open_store
    from app.db.recorder import EpisodeRecorder
    from vbt_core.protocols.runner import StepRecord

    rng = np.random.default_rng(0)
    obs = lambda: {"wrist": rng.integers(0, 255, (32, 32, 3), dtype=np.uint8),
                   "overhead": rng.integers(0, 255, (32, 32, 3), dtype=np.uint8),
                   "ee_pos": np.zeros(3, np.float32), "gripper_closed": 0}
    rec = EpisodeRecorder(open_store(sys.argv[1]), "scripted")
    rec.start("vbt", 0, {"image_height": 32, "image_width": 32}, obs())
    action = {"dx": 0.0, "dy": 0.0, "dz": 0.0, "gripper": 0, "terminate": 0}
    i = 0
    while True:  # never truncates: the parent kills it
        rec.record(StepRecord(i, action, obs(), -0.01, False, False, {}, "failure", (), rng.random(2000)))
        print(i, flush=True)
        i += 1
""")


def test_kill_9_mid_episode_leaves_a_consistent_incomplete_episode(store_url, tmp_path, monkeypatch):
    db_url = store_url
    child = subprocess.Popen([sys.executable, "-c", CHILD, db_url], stdout=subprocess.PIPE, text=True)
    try:
        for line in child.stdout:
            last_reported = int(line)
            if last_reported >= 30:
                break
        child.send_signal(signal.SIGKILL)
    finally:
        child.kill()
        child.wait()
    assert child.returncode == -signal.SIGKILL

    if db_url.startswith("sqlite"):
        raw = sqlite3.connect(tmp_path / "vbt.db")
        assert raw.execute("PRAGMA integrity_check").fetchone() == ("ok",)
        raw.close()

    monkeypatch.setenv("VBT_RECORDING_TIMEOUT_S", "1")
    time.sleep(1.2)  # the dead writer's last heartbeat goes stale
    sessions = open_store(db_url)  # the next start
    with sessions() as session:
        episode = session.scalar(select(Episode))
        steps = session.scalars(select(Step.index).order_by(Step.index)).all()
        frames = session.scalar(select(func.count()).select_from(Frame))
    assert episode.status == "incomplete" and episode.ended_at is not None
    assert steps == list(range(len(steps)))
    assert len(steps) >= last_reported + 1  # every finished step is there
    assert episode.num_steps == len(steps) and frames == len(steps) + 1
    with sessions() as session:
        [arrays] = load_episodes(session, [episode.id])
    sessions.kw["bind"].dispose()
    assert arrays.num_steps == len(steps)
    sessions.kw["bind"].dispose()
