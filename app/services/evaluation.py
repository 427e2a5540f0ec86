"""Blinded A/B evaluation: episode i of job J runs the policy `assignment[i]` (a random
shuffle of equal shares of the named checkpoints, stored in the job's params, so every policy
gets as many rollouts, to within one, and a job claimed again makes the same choices) in
ShirtGraspEnv on scene seed `base_seed + i` (random too), under the simulator config of that
policy's own training data (camera size above all). Each rollout goes through the one
episode loop under the `evaluation` protocol, is stored as an episode of the user
"evaluator" and queued for labeling with kind "evaluation"; which policy ran lives only in
`evaluation_episodes`. Rollouts are claimed one at a time, so the job's worker and any idle
evaluate-worker (or `vbt reproduce`'s processes) play one job together."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from sqlalchemy import update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from app.db import rollouts
from app.db.label_queue import enqueue
from app.db.models import Checkpoint, Episode, EvaluationEpisode, LabelRequest
from app.db.queries import dataset_episode_ids, get_dataset
from app.db.recorder import EpisodeRecorder
from vbt_core.learn import PolicyActor, load_model
from vbt_core.protocols import EVALUATION_PROTOCOL
from vbt_core.protocols.runner import EpisodeRunner
from vbt_core.sim import ShirtGraspEnv, SimConfig

EVALUATOR = "evaluator"


def assignment(seed: int, num_policies: int, episodes: int) -> np.ndarray:
    """Which policy (index into the job's checkpoints) runs each episode: blocked
    randomisation, equal counts in a seeded random order."""
    return np.random.default_rng(seed).permutation(np.arange(episodes) % num_policies)


def sim_config_of(session: Session, checkpoint: Checkpoint) -> SimConfig:
    """The simulator the checkpoint's training data came from (camera size above all)."""
    dataset = get_dataset(session, checkpoint.dataset, checkpoint.dataset_version)
    first = dataset_episode_ids(session, dataset.id, "train")[0]
    return SimConfig.from_dict(session.get(Episode, first).sim_config)


def run_evaluation(sessions: sessionmaker[Session], job_id: int, params: dict,
                   on_progress: Callable[[float], None], check: Callable[[], None], worker: str,
                   wait: bool = True, claim_timeout_s: float = 150.0) -> None:
    """Play and store the job's rollouts, claiming them one at a time (app.db.rollouts), so any
    number of workers share one job and a job claimed again resumes; `check` raises when the
    job is no longer being run. With `wait` (the job's own worker) return once every rollout
    is stored, taking over those whose claim went stale; without (a helper), once none is free."""
    ids, episodes = [int(i) for i in params["checkpoint_ids"]], int(params["episodes"])
    # the stored assignment; jobs queued before it was stored derive it from their seed
    picks = params.get("assignment") or assignment(int(params["seed"]), len(ids), episodes)
    with sessions() as session:
        checkpoints = {i: session.get(Checkpoint, i) for i in ids}
        configs = {i: sim_config_of(session, c) for i, c in checkpoints.items()}
    models = {i: load_model(c.path, c.step) for i, c in checkpoints.items()}
    recorder = EpisodeRecorder(sessions, EVALUATOR)
    envs = {config: ShirtGraspEnv(config) for config in set(configs.values())}  # one per simulator config
    runners = {i: EpisodeRunner(envs[configs[i]], sink=recorder) for i in ids}
    try:
        while True:
            check()
            index = rollouts.claim(sessions, job_id, episodes, worker, claim_timeout_s)
            if index is None:
                with sessions() as session:
                    if not wait or rollouts.stored(session, job_id) == episodes:
                        return
                time.sleep(1.0)  # others are playing the last ones
                continue
            checkpoint_id, seed = ids[int(picks[index])], int(params["base_seed"]) + index
            result = runners[checkpoint_id].run(EVALUATION_PROTOCOL, seed, PolicyActor(models[checkpoint_id]))
            if not rollouts.still_mine(sessions, job_id, index, worker):  # stalled past the timeout: retaken
                recorder.finish("discarded")
                continue
            episode_id = recorder.episode_id
            recorder.complete(result)
            try:
                with sessions.begin() as session:
                    session.add(EvaluationEpisode(job_id=job_id, index=index, episode_id=episode_id,
                                                  checkpoint_id=checkpoint_id, seed=seed))
                    session.flush()
                    enqueue(session, [episode_id], kind="evaluation")
                    # The server's queue refresh may have queued it first, as a collection episode.
                    session.execute(update(LabelRequest).where(LabelRequest.episode_id == episode_id)
                                    .values(kind="evaluation"))
            except IntegrityError:  # retaken and stored by another worker after still_mine said ours
                with sessions.begin() as session:
                    session.execute(update(Episode).where(Episode.id == episode_id).values(status="discarded"))
                continue
            with sessions() as session:
                on_progress(rollouts.stored(session, job_id) / episodes)
    finally:
        for env in envs.values():
            env.close()
