"""Which `recording` episodes have lost their writer, found by heartbeat: every stored step
beats (and `vbt serve` beats for its cockpit tabs while their operators think), so an episode
whose heartbeat is older than VBT_RECORDING_TIMEOUT_S has no live writer, whatever host or
container it ran in. Such episodes become `incomplete` (their steps stay usable, and they
resume) when any process opens the store and at every sweep of `vbt serve`. A writer swept by
mistake (stalled past the timeout) is refused at its next step, never silently continued.
Kept apart from the recorder (and its simulator imports) so opening the store runs it cheaply."""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from datetime import timedelta

from sqlalchemy import or_, update
from sqlalchemy.orm import Session, sessionmaker

from app.db.models import Episode, utcnow
from app.settings import get_settings


def beat(session_factory: sessionmaker[Session], episode_ids: Sequence[int]) -> None:
    """The writers of `episode_ids` are alive (those still recording)."""
    if episode_ids:
        with session_factory.begin() as session:
            session.execute(update(Episode).where(Episode.id.in_(list(episode_ids)), Episode.status == "recording")
                            .values(heartbeat_at=utcnow()))


def mark_interrupted(session_factory: sessionmaker[Session], timeout_s: float | None = None) -> int:
    """Episodes left `recording` with no heartbeat for `timeout_s` (default: the setting)
    become `incomplete`. Returns how many were marked."""
    timeout_s = get_settings().recording_timeout_s if timeout_s is None else timeout_s
    stale = utcnow() - timedelta(seconds=timeout_s)
    with session_factory.begin() as session:
        return session.execute(
            update(Episode).where(Episode.status == "recording",
                                  or_(Episode.heartbeat_at.is_(None), Episode.heartbeat_at < stale))
            .values(status="incomplete", ended_at=utcnow(), recorder=None)).rowcount


class RecordingSweeper:
    """`vbt serve`'s thread: every quarter of the timeout, beat for the episodes its cockpit
    tabs are recording (`live()`), then sweep the store for ones whose writer went quiet."""

    def __init__(self, session_factory: sessionmaker[Session], live: Callable[[], list[int]]):
        self._sessions, self._live = session_factory, live
        self.interval_s = get_settings().recording_timeout_s / 4
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="recording-sweeper")
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(self.interval_s):
            try:
                beat(self._sessions, self._live())
                swept = mark_interrupted(self._sessions)
                if swept:
                    print(f"recording sweep: {swept} episode(s) with no live writer marked incomplete", flush=True)
            except Exception as error:  # a store that is down now may be back at the next sweep
                print(f"recording sweep failed: {error}", flush=True)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()
