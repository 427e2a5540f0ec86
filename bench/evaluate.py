"""`vbt bench evaluate [--batch 1,2,4,8] [--workers 1,2] [--rollouts 16]`: A/B evaluation
rollouts per minute of one `vbt worker` stepping N simulators of the job together
(VBT_EVALUATE_BATCH, one batched policy call a step), and of one and two workers on one job
(they share its rollouts, app/db/rollouts.py) at N = 1, the same checkpoints and seeds each
time; and where a rollout's time goes. Prints JSON.

The store, two checkpoints (the default `small` preset, trained 2 steps on scripted Success
episodes: a model's speed does not depend on what it learned) and the jobs are made first;
the workers are long-lived, as a lab runs them, and warmed up by a job of their own (a worker
loads JAX and MuJoCo at its first rollout), so each timing is the job's own
started-to-finished span on a warm pool: loading the job's policies (and compiling them) in
every worker included, starting processes not. The bench asserts that every run stored the same rollouts (index,
policy, steps, success, lift): neither batching nor sharing a job may change its result. The
split profiles two rollouts in this process at N = 1: policy inference, physics, rendering, PNG
encoding, database (the policy's compile is left out: a warm-up rollout runs first).
Fails if the best N makes under 1.5x the rollouts a minute of N = 1 in the same run (issue
30's figure), or two workers under 1.7x one (issue 14's)."""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import subprocess
import sys
import tempfile
import threading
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

SPLIT = {  # (file suffix, function names) whose cumulative time is each part of a rollout
    "policy_inference": ("vbt_core/learn/policy.py", ("act_batch", "push")),  # the call and the frame stacks
    "physics": ("vbt_core/sim/physics.py", ("step",)),
    "rendering": ("vbt_core/sim/cameras.py", ("render",)),
    "png_encoding": ("vbt_core/data/codec.py", ("encode_png",)),
    "database": ("app/db/recorder.py", ("record",)),  # the store's write, PNG encoding taken out below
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


def start_pool(sessions, root: Path, params: dict, workers: int, batch: int) -> list:
    """`workers` long-lived `vbt worker`s, as a lab runs them, each warmed up (JAX, MuJoCo and
    the policy code loaded) by rollouts of a warm-up job, so a timed job does not count a
    process starting on the same cores."""
    env = {**os.environ, "VBT_DATABASE_URL": str(sessions.kw["bind"].url), "VBT_DATA_DIR": str(root),
           "VBT_WORKER_KINDS": "evaluate", "VBT_EVALUATE_BATCH": str(batch)}
    procs = [subprocess.Popen([sys.executable, "-m", "app.cli", "worker"], env=env, stdout=subprocess.DEVNULL)
             for _ in range(workers)]
    for _ in range(5):
        with sessions.begin() as session:
            job_id = create_job(session, "evaluate", {**params, "episodes": max(4, batch) * workers}).id
        wait_done(sessions, job_id, procs)
        warmed = rollout_workers(sessions, job_id)
        if len(warmed) == workers:
            return procs
    raise RuntimeError(f"only {len(warmed)} of {workers} workers took a warm-up rollout")


def timed_job(sessions, root: Path, params: dict, workers: int, batch: int) -> tuple[float, list]:
    """The job's started-to-finished span on a warm pool of `workers` stepping `batch`
    simulators each, and its rollouts."""
    procs = start_pool(sessions, root, params, workers, batch)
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
                                          Episode.success, Episode.lift_fraction).join(Episode, Episode.id == EvaluationEpisode.episode_id)
                                   .where(EvaluationEpisode.job_id == job_id).order_by(EvaluationEpisode.index)).all()
    assert len(rollouts) == params["episodes"], "every rollout stored once"
    helpers = len(rollout_workers(sessions, job_id))
    assert helpers == workers, f"{helpers} of {workers} workers ran the job's rollouts"
    return (job.finished_at - job.started_at).total_seconds(), [tuple(r) for r in rollouts]


def evaluate_here(sessions, params: dict) -> int:
    """An evaluation job of `params` played in this process at N = 1; its id."""
    with sessions.begin() as session:
        job_id = create_job(session, "evaluate", params).id
    run_evaluation(sessions, job_id, params, on_progress=lambda share: None, check=lambda: None, worker="bench")
    return job_id


def split(sessions, params: dict) -> dict:
    """Where a rollout's time goes at N = 1, profiled in every thread (the simulator steps on a
    lane thread of its own): milliseconds a step."""
    evaluate_here(sessions, {**params, "episodes": 2})  # warm-up: the policies' compile
    profiles = [cProfile.Profile()]

    def profile_new_thread(*_) -> None:  # threading's hook: the thread's first event starts its profile
        profiles.append(cProfile.Profile())
        profiles[-1].enable()

    threading.setprofile(profile_new_thread)
    profiles[0].enable()
    job_id = evaluate_here(sessions, {**params, "episodes": 2})
    profiles[0].disable()
    threading.setprofile(None)
    with sessions() as session:
        steps = sum(session.scalars(select(Episode.num_steps).join(EvaluationEpisode,
                                    EvaluationEpisode.episode_id == Episode.id)
                                    .where(EvaluationEpisode.job_id == job_id)))
    stats = pstats.Stats(*profiles).stats
    total = {part: sum(v[3] for (path, _, name), v in stats.items() if path.endswith(suffix) and name in functions)
             for part, (suffix, functions) in SPLIT.items()}
    total["database"] -= total["png_encoding"]
    return {f"{part}_ms_per_step": round(1000 * seconds / steps, 2) for part, seconds in total.items()}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--batch", default="1,2,4,8", help="simulators one worker steps together, comma-separated")
    parser.add_argument("--workers", default="1,2", help="worker counts to time at N = 1, comma-separated")
    parser.add_argument("--rollouts", type=int, default=16)
    args = parser.parse_args()
    plan = sorted({(1, int(n)) for n in args.batch.split(",")} | {(int(w), 1) for w in args.workers.split(",")})
    root = Path(tempfile.mkdtemp(prefix="vbt-bench-evaluate-"))
    os.environ["VBT_DATA_DIR"] = str(root)  # the artifact store's root, for this process and its helpers
    sessions, ids = setup(root)
    params = {"checkpoint_ids": ids, "episodes": args.rollouts, "seed": 0, "base_seed": 50_000}
    runs, results = [], []
    for workers, batch in plan:
        span, rollouts = timed_job(sessions, root, params, workers, batch)
        runs.append({"workers": workers, "batch": batch, "seconds": round(span, 1),
                     "rollouts_per_minute": round(60 * args.rollouts / span, 2),
                     "steps_per_s": round(sum(r[2] for r in rollouts) / span, 1)})
        results.append(rollouts)
    assert all(r == results[0] for r in results), "batching or sharing a job changed what it stored"
    base = next(r["rollouts_per_minute"] for r in runs if (r["workers"], r["batch"]) == (1, 1))
    batched = [r for r in runs if r["workers"] == 1]
    best = max(batched, key=lambda r: r["rollouts_per_minute"])
    print(json.dumps({"rollouts": args.rollouts, "runs": runs,
                      "speedup": {f"{r['workers']}x{r['batch']}": round(r["rollouts_per_minute"] / base, 2) for r in runs},
                      "best_batch": best["batch"], "speedup_goal_best_batch": 1.5, "speedup_goal_2_workers": 1.7,
                      "cpus": os.cpu_count(), "rollout_steps_mean": round(sum(r[2] for r in results[0]) / args.rollouts, 1),
                      "split": split(sessions, params)}))
    assert len(batched) == 1 or best["rollouts_per_minute"] >= 1.5 * base, "the best batch gave under 1.5x N = 1"
    two = next((r for r in runs if (r["workers"], r["batch"]) == (2, 1)), None)
    assert two is None or two["rollouts_per_minute"] >= 1.7 * base, "two workers gave under 1.7x one worker"


if __name__ == "__main__":
    main()
