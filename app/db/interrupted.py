"""Which `recording` episodes have lost their writer. Kept apart from the recorder (and its
simulator imports) so that opening the store can run it cheaply on every start."""

from __future__ import annotations

import os
import socket

from sqlalchemy import select, update
from sqlalchemy.orm import Session, sessionmaker

from app.db.models import Episode, utcnow


def recorder_tag() -> str:
    """Who is writing an episode: "host:pid"."""
    return f"{socket.gethostname()}:{os.getpid()}"


def _writer_alive(tag: str | None) -> bool:
    """Whether the process that tagged an episode may still be writing it. Only this host's
    processes can be checked; another host's are assumed alive (it cleans up its own)."""
    host, _, pid = (tag or "").rpartition(":")
    if not pid.isdigit():
        return False
    if host != socket.gethostname():
        return True
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def mark_interrupted(session_factory: sessionmaker[Session]) -> int:
    """At startup: episodes left `recording` by a dead process become `incomplete` (their
    finished steps stay usable). Returns how many were marked."""
    with session_factory.begin() as session:
        rows = session.execute(select(Episode.id, Episode.recorder)
                               .where(Episode.status == "recording")).all()
        dead = [episode_id for episode_id, tag in rows if not _writer_alive(tag)]
        if dead:
            session.execute(update(Episode).where(Episode.id.in_(dead))
                            .values(status="incomplete", ended_at=utcnow(), recorder=None))
    return len(dead)
