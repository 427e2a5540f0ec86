"""A/B evaluation runs each policy under the simulator its own training data came from, and
scores each checkpoint on its own."""

from __future__ import annotations

import threading
from datetime import timedelta

from sqlalchemy import select

from app.db.datasets import create_dataset
from app.db.evaluations import evaluation_results
from app.db.jobs import create_job
from app.db.migrate import open_store
from app.db.models import Episode, EvaluationEpisode, RolloutClaim, Step, utcnow
from app.services.collection import collect_scripted
from app.services.evaluation import run_evaluation
from app.services.jobs import evaluate_params
from app.services.training import train_config, train_on_dataset
from tests.app.worker.seed import TINY_NET
from tests.conftest import new_database
from vbt_core.sim import ShirtGraspEnv, SimConfig


def two_policies(tmp_path):
    """A store with two tiny BC checkpoints, trained on success data at 16x16 and at 24x24."""
    sessions = open_store(new_database(tmp_path))
    checkpoints = {}
    for size, seeds in ((16, range(0, 2)), (24, range(2, 4))):
        env = ShirtGraspEnv(SimConfig(image_height=size, image_width=size))
        list(collect_scripted(sessions, env, "success", seeds))
        env.close()
        with sessions.begin() as session:
            create_dataset(session, f"s{size}", {"success": 1.0}, steps=20, seed=0)
        config = train_config({"algo": "bc", "steps": 2, "batch_size": 4, "net": TINY_NET})
        checkpoints[size] = train_on_dataset(sessions, tmp_path, f"s{size}", config).id
    return sessions, checkpoints


def test_each_policy_runs_under_its_own_datas_simulator_as_the_stored_assignment_says(tmp_path):
    """The job's params, as the API makes them, hold random scenes and the assignment itself:
    rollout i plays the stored assignment[i] (here turned around, to tell it from what the
    seed would give) on scene base_seed + i."""
    sessions, checkpoints = two_policies(tmp_path)
    ids = list(checkpoints.values())
    with sessions.begin() as session:
        params = evaluate_params(session, {"checkpoint_ids": ids, "episodes": 6})
        assert sorted(params["assignment"]) == [0, 0, 0, 1, 1, 1]
        params["assignment"] = [1 - pick for pick in params["assignment"]]
        job_id = create_job(session, "evaluate", params).id
    run_evaluation(sessions, job_id, params, on_progress=lambda share: None, check=lambda: None, worker="w")
    with sessions() as session:
        ran = session.execute(select(EvaluationEpisode.checkpoint_id, Episode.sim_config)
                              .join(Episode, Episode.id == EvaluationEpisode.episode_id)).all()
        played = session.execute(select(EvaluationEpisode.index, EvaluationEpisode.checkpoint_id, Episode.seed)
                                 .join(Episode, Episode.id == EvaluationEpisode.episode_id)
                                 .order_by(EvaluationEpisode.index)).all()
        results = evaluation_results(session, job_id)
    assert [(c, seed) for _, c, seed in played] == [(ids[pick], params["base_seed"] + i)
                                                    for i, pick in enumerate(params["assignment"])]
    assert {c for c, _ in ran} == set(checkpoints.values()), "both policies ran"
    for size, checkpoint in checkpoints.items():
        assert {config["image_height"] for c, config in ran if c == checkpoint} == {size}
    assert [(r["checkpoint_id"], r["dataset"], r["episodes"]) for r in results] == \
        [(c, f"s{size}", sum(1 for c2, _ in ran if c2 == c)) for size, c in checkpoints.items()]


def test_workers_sharing_a_job_store_what_one_worker_stores(tmp_path):
    """Scene and policy depend on the rollout's index alone, so two workers claiming rollouts
    of one job as they go (one of them taking over a dead worker's stale claim) make the same
    rollouts as one worker, each index once."""
    sessions, checkpoints = two_policies(tmp_path)
    params = {"checkpoint_ids": list(checkpoints.values()), "episodes": 5, "seed": 4, "base_seed": 200}
    with sessions.begin() as session:
        whole, shared = create_job(session, "evaluate", params).id, create_job(session, "evaluate", params).id
        session.add(RolloutClaim(job_id=shared, index=2, worker="dead", claimed_at=utcnow() - timedelta(seconds=60)))
    run_evaluation(sessions, whole, params, on_progress=lambda share: None, check=lambda: None, worker="solo")
    progress: list[float] = []
    helper = threading.Thread(target=run_evaluation, args=(sessions, shared, params), kwargs={
        "on_progress": lambda share: None, "check": lambda: None, "worker": "helper", "wait": False,
        "claim_timeout_s": 30})
    helper.start()
    run_evaluation(sessions, shared, params, on_progress=progress.append, check=lambda: None, worker="owner",
                   claim_timeout_s=30)
    helper.join()

    def rollouts(job_id):
        with sessions() as session:
            return session.execute(select(EvaluationEpisode.index, EvaluationEpisode.checkpoint_id,
                                          EvaluationEpisode.seed, Episode.num_steps, Episode.success)
                                   .join(Episode, Episode.id == EvaluationEpisode.episode_id)
                                   .where(EvaluationEpisode.job_id == job_id)
                                   .order_by(EvaluationEpisode.index)).all()

    assert [r.index for r in rollouts(shared)] == list(range(5))
    assert rollouts(shared) == rollouts(whole)
    with sessions() as session:
        players = dict(session.execute(select(RolloutClaim.index, RolloutClaim.worker)
                                       .where(RolloutClaim.job_id == shared)).all())
    assert set(players.values()) <= {"owner", "helper"} and players[2] != "dead", "the stale claim was taken over"
    assert progress and progress[-1] <= 1.0


def test_a_worker_stepping_rollouts_together_stores_what_one_at_a_time_stores(tmp_path):
    """Three simulators in lockstep (both policies, both camera sizes in one batch, a lane
    refilled as its rollout ends) store every rollout step for step as one at a time does:
    a batched policy call has one shape whatever plays beside a rollout."""
    sessions, checkpoints = two_policies(tmp_path)
    params = {"checkpoint_ids": list(checkpoints.values()), "episodes": 5, "seed": 1, "base_seed": 300}
    with sessions.begin() as session:
        alone, together = create_job(session, "evaluate", params).id, create_job(session, "evaluate", params).id
    run_evaluation(sessions, alone, params, on_progress=lambda share: None, check=lambda: None, worker="w")
    progress: list[float] = []
    run_evaluation(sessions, together, params, on_progress=progress.append, check=lambda: None, worker="w", batch=3)

    def played(job_id):
        with sessions() as session:
            rows = session.execute(select(EvaluationEpisode.index, EvaluationEpisode.checkpoint_id, EvaluationEpisode.seed,
                                          Episode.num_steps, Episode.success, Episode.lift_fraction, Episode.id)
                                   .join(Episode, Episode.id == EvaluationEpisode.episode_id)
                                   .where(EvaluationEpisode.job_id == job_id).order_by(EvaluationEpisode.index)).all()
            return [(*row[:-1], session.execute(select(Step.dx, Step.dy, Step.dz, Step.gripper)
                                                .where(Step.episode_id == row[-1]).order_by(Step.index)).all())
                    for row in rows]

    assert [r[0] for r in played(together)] == list(range(5))
    assert played(together) == played(alone)
    assert progress == [n / 5 for n in range(1, 6)]
