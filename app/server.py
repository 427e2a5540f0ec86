"""`vbt serve`: the API and pages under uvicorn, and the viser cockpit, in one process."""

from __future__ import annotations

import uvicorn
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from app.api.main import create_app
from app.auth import ADMIN_TOKEN_FILE, authenticate, ensure_admin
from app.db.migrate import open_store
from app.db.models import Episode, User
from app.settings import Settings
from app.teleop.cockpit import CockpitServer
from app.teleop.session import TeleopSession
from vbt_core.sim import SimConfig


def cockpit_callbacks(sessions: sessionmaker[Session]):
    def login(token: str) -> User | None:
        with sessions() as session:
            return authenticate(session, token)

    def resumable(user: User) -> list[int]:
        with sessions() as session:
            return list(session.scalars(select(Episode.id).where(
                Episode.operator_id == user.id, Episode.status == "incomplete").order_by(Episode.id)))

    def make_session(user: User) -> TeleopSession:
        return TeleopSession(sessions, user.name, SimConfig())

    return make_session, login, resumable


def serve(settings: Settings) -> None:
    sessions = open_store(settings.database_url)
    with sessions.begin() as session:
        admin_token = ensure_admin(session, settings.data_dir)
    api_url = f"http://{settings.host}:{settings.api_port}/"
    cockpit_url = f"http://{settings.host}:{settings.cockpit_port}/"
    cockpit = CockpitServer(settings.host, settings.cockpit_port, *cockpit_callbacks(sessions))
    app = create_app(sessions, cockpit_url=cockpit_url)
    print("VBT Studio is up:")
    print(f"  pages and API  {api_url}   (OpenAPI: {api_url}docs)")
    print(f"  cockpit        {cockpit_url}")
    print(f"  database       {settings.database_url}")
    if admin_token:
        print(f"First start: created user 'admin'. Its token (also in {settings.data_dir / ADMIN_TOKEN_FILE}):")
        print(admin_token, flush=True)
    try:
        uvicorn.run(app, host=settings.host, port=settings.api_port, log_level="warning")
    finally:
        cockpit.stop()
