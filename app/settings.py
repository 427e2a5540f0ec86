"""The one settings object: environment variables with the VBT_ prefix, laptop defaults.

Later parts add their fields here (API host and port, worker options, ...)."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="VBT_", extra="ignore")

    # Any SQLAlchemy URL; PostgreSQL e.g. postgresql+psycopg://user:pw@host/vbt.
    database_url: str = "sqlite:///./vbt-data/vbt.db"
    data_dir: Path = Path("./vbt-data")
    # Where checkpoints (and exports, study folders) live (app/artifacts.py): empty for data_dir
    # itself, or s3://bucket/prefix with the endpoint of an S3-compatible server (MinIO) when it
    # is not AWS's; credentials from AWS_ACCESS_KEY_ID and AWS_SECRET_ACCESS_KEY. With a
    # bucket, processes on machines that share no disk meet there and in the database, and
    # data_dir is each one's cache.
    artifacts_url: str = ""
    artifacts_endpoint: str = ""
    # The key of the short-lived download links of exports (app/api/links.py); empty: one drawn
    # at start, so links die with the process. API replicas behind one address share one.
    link_secret: str = ""
    # The server: REST API and pages, and the viser cockpit, on loopback by default.
    host: str = "127.0.0.1"
    api_port: int = 8000
    cockpit_port: int = 8080
    # The worker: how often it heartbeats, after how long without one a running job counts as
    # abandoned (its worker died) and is claimed again, and how often an idle worker polls.
    worker_heartbeat_s: float = 5.0
    worker_timeout_s: float = 30.0
    worker_poll_s: float = 1.0
    # A job whose worker died this many times (killed, out of memory) is failed, not retried.
    worker_max_attempts: int = 3
    # The job kinds a worker takes, comma-separated (e.g. "train" on a GPU box, "evaluate" on
    # CPU boxes); empty: all of them.
    worker_kinds: str = ""
    # The rollouts of an A/B job a worker plays at once, in lockstep, one batched policy call a
    # step (app/services/evaluation.py); a rollout's result does not depend on it.
    evaluate_batch: int = Field(8, ge=1, le=32)
    # Labels come from labelers. Operators may vote too (never on their own episodes) only if
    # this is set; admins and researchers never: they see how each episode was made.
    operators_vote: bool = False
    # The side every frame a labeler sees is resampled to, whatever camera size recorded it.
    label_frame_size: int = Field(96, ge=16, le=512)
    # Votes go first where the newest success model is least sure (app/db/success_models.py:
    # in certainty bands, each labeler's own random order within a band); off: random order.
    label_queue_uncertainty_first: bool = True
    # The largest request body the API reads (bytes): larger ones are refused with 413 before
    # a byte of them is read or a token checked (app/api/body_limit.py). Every body is small
    # JSON; the largest a route needs (a dataset's mix, a job's params) is a few kilobytes.
    max_body_bytes: int = Field(1 << 20, ge=1024)
    # Cockpit tabs one user may be logged in on at once (each runs a simulator).
    cockpit_tabs_per_user: int = Field(2, ge=1)
    # A `recording` episode whose writer has not beaten for this long (no step stored, no
    # cockpit heartbeat) is marked incomplete (app/db/interrupted.py).
    recording_timeout_s: float = Field(120.0, gt=0)
    # Set by `vbt serve` for the worker it starts: the worker stops when serve is gone.
    worker_parent_pid: int | None = None


def get_settings() -> Settings:
    """Read afresh on each call (it is cheap), so a test or a subprocess that sets VBT_*
    variables sees them without cache juggling."""
    return Settings()
