"""The worker's `analyze` job: play on from a stored step (services/branch.py), one rollout
after another, each rollout's return written to the job's metrics as it lands and the
Monte Carlo summary (mean return beside the critic's Q) as the last record."""

from __future__ import annotations

from app.db.models import Checkpoint
from app.services.branch import monte_carlo
from app.worker.context import JobContext


def analyze_job(ctx: JobContext) -> None:
    params, rows = ctx.job.params, []

    def on_rollout(index: int, row: dict) -> None:
        rows.append(row)
        ctx.report(progress=(index + 1) / params["rollouts"], metrics=list(rows))

    with ctx.sessions() as session:
        result = monte_carlo(session, session.get(Checkpoint, params["checkpoint_id"]), params["episode_id"],
                             params["step"], params["rollouts"], params["seed"], params.get("action"), on_rollout)
    ctx.report(progress=1.0, metrics=[*rows, {"summary": result}])
