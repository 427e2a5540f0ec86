"""Episodes for labeling tests, written straight into a store (much faster than `vbt collect`).

Frame i of an episode with seed s is a flat image of value (7 s + i) % 256 (wrist) and its
complement (overhead), so a test can tell which frame an image URL served."""

from __future__ import annotations

import io
import itertools
import urllib.request

import numpy as np
from PIL import Image
from sqlalchemy import text

from app.db.label_queue import refresh_queue
from app.db.migrate import open_store
from app.db.recorder import EpisodeRecorder
from vbt_core.protocols.runner import StepRecord

SIZE = 8
_seeds = itertools.count(1000)


def frame_value(seed: int, index: int) -> int:
    return (seed * 7 + index) % 256


def obs(seed: int, index: int, size: int = SIZE) -> dict:
    value = frame_value(seed, index)
    return {"wrist": np.full((size, size, 3), value, np.uint8),
            "overhead": np.full((size, size, 3), 255 - value, np.uint8),
            "ee_pos": np.zeros(3, np.float32), "gripper_closed": 0}


def png_value(png: bytes) -> int:
    return int(np.asarray(Image.open(io.BytesIO(png)))[0, 0, 0])


def png_size(png: bytes) -> tuple[int, int]:
    return Image.open(io.BytesIO(png)).size


def get_png(live_server, token: str, url: str) -> bytes:
    request = urllib.request.Request(live_server.api + url, headers={"Authorization": f"Bearer {token}"})
    with urllib.request.urlopen(request, timeout=30) as response:
        assert response.headers["Content-Type"] == "image/png"
        return response.read()


def record(sessions, success: bool = True, protocol: str = "vbt", operator: str = "scripted",
           num_steps: int = 6, size: int = SIZE) -> tuple[int, int]:
    """A complete episode with `size` x `size` frames; returns (episode id, seed)."""
    seed = next(_seeds)
    recorder = EpisodeRecorder(sessions, operator)
    episode_id = recorder.start(protocol, seed, {"image_height": size, "image_width": size}, obs(seed, 0, size))
    for i in range(num_steps):
        last = i == num_steps - 1
        action = {"dx": 0.0, "dy": 0.0, "dz": 0.01, "gripper": 1, "terminate": int(last)}
        recorder.record(StepRecord(i, action, obs(seed, i + 1, size), -0.01 + (1.0 if last and success else 0.0),
                                   last, False, {}, "succeed", (), np.zeros(4)))
    recorder.finish("complete", success=success, lift_fraction=0.9 if success else 0.1, conforms=True)
    return episode_id, seed


class Store:
    """A live server's database, opened from the test process."""

    def __init__(self, url: str):
        self.sessions = open_store(url)

    def record(self, **kwargs) -> int:
        return record(self.sessions, **kwargs)[0]

    def key(self, episode_id: int) -> str:
        """The episode's labeling queue key (what labelers know it by), queueing it first as the
        server's next request would."""
        with self.sessions() as session:
            refresh_queue(session)
        return self.scalar("SELECT key FROM label_requests WHERE episode_id = :e", e=episode_id)

    def scalar(self, sql: str, **params):
        with self.sessions() as session:
            return session.execute(text(sql), params).scalar()

    def rows(self, sql: str, **params) -> list:
        with self.sessions() as session:
            return session.execute(text(sql), params).all()

    def close(self) -> None:
        self.sessions.kw["bind"].dispose()
