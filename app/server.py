"""`vbt serve`: the API and pages under uvicorn, and the viser cockpit, in one process, plus
(by default) one `vbt worker` subprocess: a process of its own, so training never stalls the
API, and a worker that dies takes nothing else with it."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path

import uvicorn
from sqlalchemy.orm import Session, sessionmaker

from app.api.main import create_app
from app.auth import ADMIN_TOKEN_FILE, authenticate, ensure_admin, forget_admin_token_file
from app.db.engine import private_dir
from app.db.interrupted import RecordingSweeper
from app.db.migrate import open_store
from app.db.models import User
from app.db.queries import resumable_episode_ids
from app.settings import Settings
from app.teleop.cockpit import CockpitServer
from app.teleop.session import TeleopSession
from vbt_core.sim import SimConfig


def cockpit_callbacks(sessions: sessionmaker[Session], data_dir: Path):
    def login(token: str) -> User | None:
        with sessions() as session:
            user = authenticate(session, token)
        if user is not None and user.role == "admin":
            forget_admin_token_file(data_dir, token)  # its first use, as through the API
        return user

    def resumable(user: User) -> list[int]:
        with sessions() as session:
            return resumable_episode_ids(session, user.id)

    def make_session(user: User) -> TeleopSession:
        return TeleopSession(sessions, user.name, SimConfig())

    return make_session, login, resumable


def start_worker(settings: Settings) -> subprocess.Popen:
    """`vbt worker` on the same database and data folder (it inherits the environment)."""
    return subprocess.Popen([sys.executable, "-m", "app.cli", "worker"],
                            env={**os.environ, "VBT_DATABASE_URL": settings.database_url,
                                 "VBT_DATA_DIR": str(settings.data_dir),
                                 "VBT_WORKER_PARENT_PID": str(os.getpid())})


def stop_worker(worker: subprocess.Popen) -> None:
    """SIGTERM: the worker hands its job back to the queue, so the next one resumes it at once."""
    worker.terminate()
    try:
        worker.wait(timeout=30)
    except subprocess.TimeoutExpired:
        worker.kill()


class WorkerKeeper:
    """The worker `vbt serve` started, started again whenever it dies (a crash, the OOM
    killer): its job goes back to the queue after the heartbeat timeout, and is failed after
    VBT_WORKER_MAX_ATTEMPTS deaths, so a job that kills every worker cannot loop forever."""

    def __init__(self, settings: Settings, check_s: float = 2.0):
        self.settings, self.check_s = settings, check_s
        self.process = start_worker(settings)
        self.restarts = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, daemon=True)
        self._thread.start()

    def _watch(self) -> None:
        while not self._stop.wait(self.check_s):
            code = self.process.poll()
            if code is not None and not self._stop.is_set():
                self.restarts += 1
                print(f"worker pid {self.process.pid} exited ({code}); starting another", flush=True)
                self.process = start_worker(self.settings)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()
        stop_worker(self.process)


def serve(settings: Settings, worker: bool = True) -> None:
    private_dir(settings.data_dir)
    sessions = open_store(settings.database_url)
    with sessions.begin() as session:
        admin_token = ensure_admin(session, settings.data_dir)
    api_url = f"http://{settings.host}:{settings.api_port}/"
    cockpit_url = f"http://{settings.host}:{settings.cockpit_port}/"
    cockpit = CockpitServer(settings.host, settings.cockpit_port, *cockpit_callbacks(sessions, settings.data_dir))
    sweeper = RecordingSweeper(sessions, cockpit.recording_episodes)
    app = create_app(sessions, cockpit_url=cockpit_url)
    print("VBT Studio is up:")
    print(f"  pages and API  {api_url}   (OpenAPI: {api_url}docs)")
    print(f"  cockpit        {cockpit_url}")
    print(f"  database       {settings.database_url}")
    keeper = WorkerKeeper(settings) if worker else None
    print(f"  worker         {f'pid {keeper.process.pid} (restarted if it dies)' if keeper else 'none (--no-worker)'}")
    if admin_token:
        print(f"First start: created user 'admin'. Its token (also in {settings.data_dir / ADMIN_TOKEN_FILE}):")
        print(admin_token, flush=True)
    try:
        uvicorn.run(app, host=settings.host, port=settings.api_port, log_level="warning")
    finally:
        sweeper.stop()
        cockpit.stop()
        if keeper is not None:
            keeper.stop()
