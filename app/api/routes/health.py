from fastapi import APIRouter, Request

from app.api.deps import READERS, SessionDep
from app.api.schemas import Health
from app.auth import authenticate
from app.db.workers import worker_report
from app.settings import get_settings

router = APIRouter(prefix="/health", tags=["health"])


@router.get("", response_model=Health, response_model_exclude_unset=True)
def health(session: SessionDep, request: Request) -> Health:
    """Open to all: up (ok) or degraded (queued jobs that no live worker takes). With a
    researcher's or admin's token, also its database, who works the queue and what waits.
    (The token is read by hand: an open operation declares no security scheme.)"""
    report = worker_report(session, get_settings().worker_timeout_s)
    status = "degraded" if report["unserved"] else "ok"
    scheme, _, token = request.headers.get("Authorization", "").partition(" ")
    user = authenticate(session, token if scheme.lower() == "bearer" else None)
    if user is None or user.role not in READERS:
        return Health(status=status)
    return Health(status=status, database=session.get_bind().dialect.name, **report)
