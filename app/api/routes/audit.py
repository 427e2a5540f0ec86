"""The audit trail, for admins: who created or disabled users, rotated tokens, reopened labels
and cancelled jobs, newest first, a page at a time."""

from typing import Literal

from fastapi import APIRouter, Query

from app.api.deps import AdminUser, QueryId, SessionDep
from app.api.schemas import AuditOut
from app.db import audit
from app.db.models import AUDIT_ACTIONS

router = APIRouter(tags=["audit"])


@router.get("/audit", response_model=list[AuditOut])
def events(session: SessionDep, _: AdminUser, action: Literal[*AUDIT_ACTIONS] | None = None,
           before: QueryId | None = Query(default=None, description="only events older than this id (the next page)"),
           limit: int = Query(default=100, ge=1, le=500)) -> list[AuditOut]:
    return [AuditOut(id=e.id, at=e.created_at, actor=e.actor.name if e.actor else None, action=e.action,
                     target=e.target, detail=e.detail or {}) for e in audit.events(session, action, before, limit)]
