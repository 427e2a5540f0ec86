"""The audit trail: one row per change to who may do what (users created, tokens rotated or
revoked) and per withdrawal of work (labels reopened, jobs cancelled), written in the same
transaction as the change, so the trail and the store cannot disagree. Callers commit."""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.db.models import AUDIT_ACTIONS, AuditEvent, User


def record(session: Session, actor: User | None, action: str, target: str, **detail: Any) -> None:
    """Append one event; `actor` None is the command line on the store's host."""
    if action not in AUDIT_ACTIONS:
        raise ValueError(f"action: expected one of {', '.join(AUDIT_ACTIONS)}, got {action!r}")
    session.add(AuditEvent(actor_id=None if actor is None else actor.id, action=action, target=target,
                           detail=detail or None))
    session.flush()


def events(session: Session, action: str | None = None, before: int | None = None, limit: int = 100) -> list[AuditEvent]:
    """The newest events first, of one action or all; `before`: only ids below it (the next page)."""
    query = select(AuditEvent).order_by(AuditEvent.id.desc()).limit(limit)
    if action is not None:
        query = query.where(AuditEvent.action == action)
    if before is not None:
        query = query.where(AuditEvent.id < before)
    return list(session.scalars(query))
