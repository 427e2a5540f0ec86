"""The FastAPI app: REST under /api, OpenAPI at /docs, the pages of static/ at /."""

from __future__ import annotations

from pathlib import Path

from fastapi import FastAPI
from fastapi.staticfiles import StaticFiles
from sqlalchemy.orm import Session, sessionmaker

from app.api import errors
from app.api.body_limit import BodyLimit
from app.api.routes import (audit, checkpoints, datasets, episodes, evaluations, exports, health, jobs, labels, research,
                            review, users)
from app.settings import get_settings

STATIC_DIR = Path(__file__).resolve().parents[2] / "static"


def create_app(sessions: sessionmaker[Session], cockpit_url: str = "") -> FastAPI:
    app = FastAPI(title="VBT Studio", version="0.1.0")
    errors.install(app)
    app.add_middleware(BodyLimit, max_bytes=get_settings().max_body_bytes)
    app.state.sessions = sessions
    app.state.cockpit_url = cockpit_url
    for module in (health, users, audit, episodes, review, labels, datasets, exports, jobs, checkpoints, evaluations,
                   research):
        app.include_router(module.router, prefix="/api")

    @app.get("/api/config", tags=["health"])
    def config() -> dict:
        """Open: where the cockpit is, for the landing page's link."""
        return {"cockpit_url": app.state.cockpit_url}

    # The pages answer whatever no route matches. Not a mount at "/": a mount matches every
    # path, so an API path asked with a method it lacks (OPTIONS) got StaticFiles' bare 405
    # instead of the route's 405 with its Allow header (RFC 9110).
    app.router.default = StaticFiles(directory=STATIC_DIR, html=True)
    return app
