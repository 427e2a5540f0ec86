"""What a job handler is handed: the store, the settings, its claimed job, and `report`,
which raises `JobLost` once the job is no longer this claim's (cancelled, or re-claimed
after a stall), so the handler stops at once. Its own module so that the loop and the
handlers import it, not each other."""

from __future__ import annotations

import threading
from collections.abc import Callable

from sqlalchemy.orm import Session, sessionmaker

from app.db.jobs import touch
from app.db.models import Job
from app.settings import Settings


class JobLost(Exception):
    """The job was cancelled or taken over: stop without writing to it."""


class JobContext:
    def __init__(self, sessions: sessionmaker[Session], settings: Settings, job: Job):
        self.sessions, self.settings, self.job = sessions, settings, job
        self.lost = threading.Event()

    def report(self, **values) -> None:
        """Write progress or metrics (with a heartbeat); JobLost if the job is not ours any more."""
        if self.lost.is_set() or not touch(self.sessions, self.job, **values):
            self.lost.set()
            raise JobLost(f"job {self.job.id}: no longer ours")

    def check(self) -> None:
        if self.lost.is_set():
            raise JobLost(f"job {self.job.id}: no longer ours")


Handler = Callable[[JobContext], None]
