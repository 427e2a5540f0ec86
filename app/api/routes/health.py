from fastapi import APIRouter

from app.api.deps import SessionDep
from app.api.schemas import Health
from app.db.workers import worker_report
from app.settings import get_settings

router = APIRouter(prefix="/health", tags=["health"])


@router.get("", response_model=Health)
def health(session: SessionDep) -> Health:
    """Open to all: the server is up, its database answers, and who works the queue."""
    report = worker_report(session, get_settings().worker_timeout_s)
    return Health(status="degraded" if report["unserved"] else "ok", database=session.get_bind().dialect.name,
                  **report)
