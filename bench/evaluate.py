"""`vbt bench evaluate [--workers 1,2] [--rollouts 16]`: A/B evaluation rollouts per minute with
one and with two `vbt worker` processes on one job (they share its rollouts, app/db/rollouts.py),
the same checkpoints and seeds each time; and where a rollout's time goes. Prints JSON.

The store, two checkpoints (the default `small` preset, trained 2 steps on scripted Success
episodes: a model's speed does not depend on what it learned) and the jobs are made first;
the workers are long-lived, as a lab runs them, and warmed up by a job of their own (a worker
loads JAX and MuJoCo at its first rollout), so each timing is the job's own
started-to-finished span on a warm pool: loading the job's policies (and compiling them) in
every worker included, starting processes not. The bench asserts that every worker count stored the same rollouts
(index, policy, steps, success): sharing a job must not change its result. The split profiles
two rollouts in this process: policy inference, physics, rendering, PNG encoding, database.
Fails if two workers make under 1.7x one worker's rollouts a minute (issue 14's figure)."""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from sqlalchemy import select

from app.db.datasets import create_dataset
from app.db.jobs import create_job
from app.db.migrate import open_store
from app.db.models import Episode, EvaluationEpisode, Job, RolloutClaim
from app.services.collection import collect_scripted
from app.services.evaluation import run_evaluation
from app.services.training import train_config, train_on_dataset
from vbt_core.sim import ShirtGraspEnv, SimConfig

SPLIT = {  # (file suffix, function name) whose cumulative time is each part of a rollout
    "policy_inference": ("vbt_core/learn/policy.py", "__call__"),
    "physics": ("vbt_core/sim/physics.py", "step"),
    "rendering": ("vbt_core/sim/cameras.py", "render"),
    "png_encoding": ("vbt_core/data/codec.py", "encode_png"),
    "database": ("app/db/recorder.py", "record"),  # the store's write, PNG encoding taken out below
}


def setup(root: Path):
    sessions = open_store(f"sqlite:///{root / 'vbt.db'}")
    env = ShirtGraspEnv(SimConfig())
    list(collect_scripted(sessions, env, "success", range(3)))
    env.close()
    with sessions.begin() as session:
        create_dataset(session, "bench", {"success": 1.0}, steps=60)
    ids = [train_on_dataset(sessions, root, "bench", train_config({"algo": "bc", "steps": 2, "seed": seed})).id
           for seed in (0, 1)]
    return sessions, ids


def wait_done(sessions, job_id: int, procs: list) -> Job:
    while True:
        with sessions() as session:
            job = session.get(Job, job_id)
        if job.status in ("done", "failed", "cancelled"):
            assert job.status == "done", job.error
            return job
        assert all(p.poll() is None for p in procs), "a worker died"
        time.sleep(0.2)


def rollout_workers(sessions, job_id: int) -> set[str]:
    """The workers that claimed a rollout of the job (its claims outlive it)."""
    with sessions() as session:
        return set(session.scalars(select(RolloutClaim.worker).where(RolloutClaim.job_id == job_id)))


def start_pool(sessions, root: Path, params: dict, workers: int) -> list:
    """`workers` long-lived `vbt worker`s, as a lab runs them, each warmed up (JAX, MuJoCo and
    the policy code loaded) by rollouts of a warm-up job, so a timed job does not count a
    process starting on the same cores."""
    env = {**os.environ, "VBT_DATABASE_URL": str(sessions.kw["bind"].url), "VBT_DATA_DIR": str(root),
           "VBT_WORKER_KINDS": "evaluate"}
    procs = [subprocess.Popen([sys.executable, "-m", "app.cli", "worker"], env=env, stdout=subprocess.DEVNULL)
             for _ in range(workers)]
    for _ in range(5):
        with sessions.begin() as session:
            job_id = create_job(session, "evaluate", {**params, "episodes": 4 * workers}).id
        wait_done(sessions, job_id, procs)
        warmed = rollout_workers(sessions, job_id)
        if len(warmed) == workers:
            return procs
    raise RuntimeError(f"only {len(warmed)} of {workers} workers took a warm-up rollout")


def timed_job(sessions, root: Path, params: dict, workers: int) -> tuple[float, list]:
    """The job's started-to-finished span on a warm pool of `workers`, and its rollouts."""
    procs = start_pool(sessions, root, params, workers)
    try:
        with sessions.begin() as session:
            job_id = create_job(session, "evaluate", params).id
        job = wait_done(sessions, job_id, procs)
    finally:
        for proc in procs:
            proc.terminate()
        for proc in procs:
            proc.wait(timeout=60)
    with sessions() as session:
        rollouts = session.execute(select(EvaluationEpisode.index, EvaluationEpisode.checkpoint_id, Episode.num_steps,
                                          Episode.success).join(Episode, Episode.id == EvaluationEpisode.episode_id)
                                   .where(EvaluationEpisode.job_id == job_id).order_by(EvaluationEpisode.index)).all()
    assert len(rollouts) == params["episodes"], "every rollout stored once"
    helpers = len(rollout_workers(sessions, job_id))
    assert helpers == workers, f"{helpers} of {workers} workers ran the job's rollouts"
    return (job.finished_at - job.started_at).total_seconds(), [tuple(r) for r in rollouts]


def split(sessions, params: dict) -> dict:
    with sessions.begin() as session:
        job_id = create_job(session, "evaluate", {**params, "episodes": 2}).id
    profile = cProfile.Profile()
    profile.enable()
    run_evaluation(sessions, job_id, {**params, "episodes": 2}, on_progress=lambda share: None,
                   check=lambda: None, worker="bench")
    profile.disable()
    with sessions() as session:
        steps = sum(session.scalars(select(Episode.num_steps).join(EvaluationEpisode,
                                    EvaluationEpisode.episode_id == Episode.id)
                                    .where(EvaluationEpisode.job_id == job_id)))
    stats = pstats.Stats(profile).stats
    total = {part: sum(v[3] for (path, _, name), v in stats.items() if path.endswith(suffix) and name == function)
             for part, (suffix, function) in SPLIT.items()}
    total["database"] -= total["png_encoding"]
    return {f"{part}_ms_per_step": round(1000 * seconds / steps, 2) for part, seconds in total.items()}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--workers", default="1,2", help="worker counts to time, comma-separated")
    parser.add_argument("--rollouts", type=int, default=16)
    args = parser.parse_args()
    counts = [int(n) for n in args.workers.split(",")]
    root = Path(tempfile.mkdtemp(prefix="vbt-bench-evaluate-"))
    sessions, ids = setup(root)
    params = {"checkpoint_ids": ids, "episodes": args.rollouts, "seed": 0, "base_seed": 50_000}
    runs, results = [], []
    for workers in counts:
        span, rollouts = timed_job(sessions, root, params, workers)
        runs.append({"workers": workers, "seconds": round(span, 1), "rollouts_per_minute": round(60 * args.rollouts / span, 2),
                     "steps_per_s": round(sum(r[2] for r in rollouts) / span, 1)})
        results.append(rollouts)
    assert all(r == results[0] for r in results), "sharing a job changed what it stored"
    base = runs[0]["rollouts_per_minute"]
    print(json.dumps({"rollouts": args.rollouts, "runs": runs,
                      "speedup": {str(r["workers"]): round(r["rollouts_per_minute"] / base, 2) for r in runs},
                      "speedup_goal_2_workers": 1.7, "cpus": os.cpu_count(),
                      "rollout_steps_mean": round(sum(r[2] for r in results[0]) / args.rollouts, 1),
                      "split": split(sessions, params)}))
    two = next((r for r in runs if r["workers"] == 2), None)
    assert two is None or two["rollouts_per_minute"] >= 1.7 * base, "two workers gave under 1.7x one worker"


if __name__ == "__main__":
    main()
