"""`vbt worker`'s loop: claim a job, run its handler (context.py says what it is handed) with
a heartbeat thread beside it, record how it ended."""

from __future__ import annotations

import os
import signal
import threading
import time
import traceback

from sqlalchemy.orm import Session, sessionmaker

from app.db import workers
from app.db.jobs import claim, finish, touch, worker_tag
from app.db.models import Job
from app.settings import Settings
from app.worker.context import Handler, JobContext, JobLost


RUNNABLE_KINDS = ("train", "evaluate", "reproduce", "analyze", "success", "export")  # what handlers() runs


def handlers() -> dict[str, Handler]:
    # Imported here: they pull in JAX and MuJoCo, which `vbt serve` itself never needs.
    from app.worker.analyze import analyze_job
    from app.worker.evaluate import evaluate_job
    from app.worker.export import export_job
    from app.worker.reproduce import reproduce_job
    from app.worker.success import success_job
    from app.worker.train import run_training

    return {"train": run_training, "evaluate": evaluate_job, "reproduce": reproduce_job, "analyze": analyze_job,
            "success": success_job, "export": export_job}


def _orphaned(settings: Settings) -> bool:
    """A worker started by `vbt serve` outlives it only by mistake (serve was killed -9)."""
    return settings.worker_parent_pid is not None and os.getppid() != settings.worker_parent_pid


def _beat(ctx: JobContext, stop: threading.Event) -> None:
    while not stop.wait(ctx.settings.worker_heartbeat_s):
        if _orphaned(ctx.settings):
            os.kill(os.getpid(), signal.SIGTERM)  # hands the job back, as a normal stop does
            return
        workers.beat(ctx.sessions, ctx.job.worker, ctx.job.id)
        if not touch(ctx.sessions, ctx.job):
            ctx.lost.set()
            return


def run_job(sessions: sessionmaker[Session], settings: Settings, job: Job, table: dict[str, Handler]) -> str:
    """Run one claimed job to its end; returns the status it ended with (as this worker saw it)."""
    ctx, stop = JobContext(sessions, settings, job), threading.Event()
    beat = threading.Thread(target=_beat, args=(ctx, stop), daemon=True)
    beat.start()
    try:
        handler = table.get(job.kind)
        if handler is None:
            raise ValueError(f"kind: this worker runs {', '.join(table)}, not {job.kind!r}")
        handler(ctx)
        return "done" if finish(sessions, job, "done") else "lost"
    except JobLost:
        return "lost"
    except (KeyboardInterrupt, SystemExit):
        touch(sessions, job, status="queued")  # stopped on purpose: let the next worker resume it now
        raise
    except Exception as error:  # noqa: BLE001 - any failure is the job's, recorded for the UI
        message = f"{type(error).__name__}: {error}"
        traceback.print_exc()
        finish(sessions, job, "failed", error=message[:4000])
        return "failed"
    finally:
        stop.set()
        beat.join()


def _helped(sessions: sessionmaker[Session], settings: Settings, tag: str) -> bool:
    """With no job to claim, play free rollouts of an evaluation another worker runs."""
    from app.db.rollouts import claim_timeout_s, joinable

    job = joinable(sessions, claim_timeout_s(settings))  # cheap; JAX and MuJoCo load only to help
    if job is None or job.worker == tag:
        return False
    from app.worker.evaluate import help_evaluate

    workers.beat(sessions, tag, job.id)
    try:
        helped = help_evaluate(sessions, settings, job, tag)
    except Exception:  # noqa: BLE001 - the job is its owner's to fail; this worker goes on
        traceback.print_exc()
        helped = None
    workers.beat(sessions, tag, None)
    if helped is not None:
        print(f"worker {tag}: helped with job {helped}'s rollouts", flush=True)
    return helped is not None


def _exit(*_) -> None:
    raise SystemExit(0)


def job_kinds(settings: Settings) -> list[str]:
    """The kinds this worker takes (settings.worker_kinds); ValueError naming an unknown one."""
    kinds = [k.strip() for k in settings.worker_kinds.split(",") if k.strip()] or list(RUNNABLE_KINDS)
    unknown = [k for k in kinds if k not in RUNNABLE_KINDS]
    if unknown:
        raise ValueError(f"kinds: {unknown} are not job kinds a worker runs; allowed: {', '.join(RUNNABLE_KINDS)}")
    return kinds


def work(sessions: sessionmaker[Session], settings: Settings, once: bool = False) -> int:
    """Claim and run jobs of this worker's kinds until stopped (SIGTERM/SIGINT); with `once`,
    until none is queued. Returns how many jobs this worker ran."""
    signal.signal(signal.SIGTERM, _exit)
    tag, table, ran, kinds = worker_tag(), None, 0, job_kinds(settings)
    workers.register(sessions, tag, kinds)
    print(f"worker {tag}: waiting for jobs ({', '.join(kinds)})", flush=True)
    last_beat = time.monotonic()
    try:
        while True:
            job = claim(sessions, tag, settings.worker_timeout_s, kinds=kinds, max_attempts=settings.worker_max_attempts)
            if job is None and "evaluate" in kinds and _helped(sessions, settings, tag):
                last_beat = time.monotonic()
                continue
            if job is None:
                if once or _orphaned(settings):
                    return ran
                if time.monotonic() - last_beat >= settings.worker_heartbeat_s:
                    workers.beat(sessions, tag, None)
                    last_beat = time.monotonic()
                time.sleep(settings.worker_poll_s)
                continue
            print(f"worker {tag}: job {job.id} ({job.kind}, attempt {job.attempt})", flush=True)
            workers.beat(sessions, tag, job.id)
            table = table or handlers()  # loaded on the first job: an idle worker stays light
            status = run_job(sessions, settings, job, table)
            print(f"worker {tag}: job {job.id} {status}", flush=True)
            workers.beat(sessions, tag, None)
            last_beat = time.monotonic()
            ran += 1
    finally:
        workers.deregister(sessions, tag)
