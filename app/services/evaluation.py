"""Blinded A/B evaluation: episode i of job J runs the policy `assignment[i]` (a random
shuffle of equal shares of the named checkpoints, stored in the job's params, so every policy
gets as many rollouts, to within one, and a job claimed again makes the same choices) in
ShirtGraspEnv on scene seed `base_seed + i` (random too), under the simulator config of that
policy's own training data (camera size above all). Each rollout goes through the one
episode loop under the `evaluation` protocol, is stored as an episode of the user
"evaluator" and queued for labeling with kind "evaluation"; which policy ran lives only in
`evaluation_episodes`. Rollouts are claimed one at a time, so the job's worker and any idle
evaluate-worker (or `vbt reproduce`'s processes) play one job together.

A worker plays `batch` rollouts at once (VBT_EVALUATE_BATCH), in lockstep: each simulator on a
thread of its own (MuJoCo's step and render release the GIL), one policy call a step for all
the rollouts of a policy, each row computed on its own (vbt_core.learn.policy.act_batch), so a
rollout's result does not depend on how many play beside it."""

from __future__ import annotations

import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from concurrent.futures import wait as wait_all
from dataclasses import dataclass, field

import numpy as np
from sqlalchemy import update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from app.artifacts import checkpoint_workdir
from app.db import rollouts
from app.db.label_queue import enqueue
from app.db.models import Checkpoint, Episode, EvaluationEpisode, LabelRequest
from app.db.queries import dataset_episode_ids, get_dataset
from app.db.recorder import EpisodeRecorder
from vbt_core.contract import Action
from vbt_core.learn import Model, load_model
from vbt_core.learn.policy import FrameStack, act_batch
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


@dataclass
class Rollout:
    """Rollout `index` of the job as a lane plays it: its policy, scene and the frames it has seen."""

    index: int
    checkpoint_id: int
    seed: int
    frames: FrameStack = field(default_factory=FrameStack)
    observation: dict = field(default_factory=dict)


class Lane:
    """One simulator of a worker's batch, always on its own thread (a GL context belongs to the
    thread that made it), with the recorder of the rollout it plays."""

    def __init__(self, sessions: sessionmaker[Session]):
        self._thread = ThreadPoolExecutor(1, thread_name_prefix="evaluation-lane")
        self.recorder = EpisodeRecorder(sessions, EVALUATOR, buffered=True)  # a rollout is replayed whole
        self._runners: dict[SimConfig, EpisodeRunner] = {}  # one simulator per config, made on first use
        self.runner: EpisodeRunner | None = None
        self.rollout: Rollout | None = None

    def start(self, rollout: Rollout, config: SimConfig) -> Future:
        def start() -> None:
            if config not in self._runners:
                self._runners[config] = EpisodeRunner(ShirtGraspEnv(config), sink=self.recorder)
            self.runner, self.rollout = self._runners[config], rollout
            rollout.observation = self.runner.start(EVALUATION_PROTOCOL, rollout.seed)
        return self._thread.submit(start)

    def step(self, action: Action) -> Future:
        """Future of whether the rollout has ended."""
        def step() -> bool:
            self.rollout.observation = self.runner.step(action).observation
            return self.runner.env.done
        return self._thread.submit(step)

    def close(self) -> None:
        def close() -> None:
            for runner in self._runners.values():
                runner.env.close()
        self._thread.submit(close).result()
        self._thread.shutdown()


def results(futures: list[Future]) -> list:
    """Every future's result, once all have finished (the first error raised after)."""
    wait_all(futures)
    return [future.result() for future in futures]


def policy_actions(models: dict[int, Model], playing: list[Lane], rows: int) -> list[Action]:
    """Each playing lane's next action: one act_batch call of `rows` rows (the worker's batch:
    one compiled shape) per policy for all its rollouts."""
    stacks = [lane.rollout.frames.push(lane.rollout.observation) for lane in playing]
    actions: list[Action | None] = [None] * len(playing)
    for checkpoint_id, model in models.items():
        picked = [i for i, lane in enumerate(playing) if lane.rollout.checkpoint_id == checkpoint_id]
        for i, action in zip(picked, act_batch(model, [stacks[i] for i in picked], rows)):
            actions[i] = action
    return actions


def store_rollout(sessions: sessionmaker[Session], job_id: int, lane: Lane, worker: str) -> bool:
    """Store the lane's ended rollout as the job's (False: another worker retook it meanwhile)."""
    rollout, recorder = lane.rollout, lane.recorder
    lane.rollout = None
    if not rollouts.still_mine(sessions, job_id, rollout.index, worker):  # stalled past the timeout: retaken
        recorder.finish("discarded")
        return False
    episode_id = recorder.episode_id
    recorder.complete(lane.runner.result())
    try:
        with sessions.begin() as session:
            session.add(EvaluationEpisode(job_id=job_id, index=rollout.index, episode_id=episode_id,
                                          checkpoint_id=rollout.checkpoint_id, seed=rollout.seed))
            session.flush()
            enqueue(session, [episode_id], kind="evaluation")
            # The server's queue refresh may have queued it first, as a collection episode.
            session.execute(update(LabelRequest).where(LabelRequest.episode_id == episode_id)
                            .values(kind="evaluation"))
    except IntegrityError:  # retaken and stored by another worker after still_mine said ours
        with sessions.begin() as session:
            session.execute(update(Episode).where(Episode.id == episode_id).values(status="discarded"))
        return False
    return True


def run_evaluation(sessions: sessionmaker[Session], job_id: int, params: dict,
                   on_progress: Callable[[float], None], check: Callable[[], None], worker: str,
                   wait: bool = True, claim_timeout_s: float = 150.0, batch: int = 1) -> None:
    """Play and store the job's rollouts, `batch` at a time, claiming them one by one
    (app.db.rollouts), so any number of workers share one job and a job claimed again resumes;
    `check` raises when the job is no longer being run. With `wait` (the job's own worker)
    return once every rollout is stored, taking over those whose claim went stale; without (a
    helper), once none is free and its own are stored."""
    ids, episodes = [int(i) for i in params["checkpoint_ids"]], int(params["episodes"])
    # the stored assignment; jobs queued before it was stored derive it from their seed
    picks = params.get("assignment") or assignment(int(params["seed"]), len(ids), episodes)
    with sessions() as session:
        checkpoints = {i: session.get(Checkpoint, i) for i in ids}
        configs = {i: sim_config_of(session, c) for i, c in checkpoints.items()}
    models = {i: load_model(checkpoint_workdir(c), c.step) for i, c in checkpoints.items()}
    lanes = [Lane(sessions) for _ in range(max(1, batch))]
    try:
        while True:
            starting = []
            for lane in (lane for lane in lanes if lane.rollout is None):
                check()
                index = rollouts.claim(sessions, job_id, episodes, worker, claim_timeout_s)
                if index is None:
                    break
                checkpoint_id = ids[int(picks[index])]
                starting.append(lane.start(Rollout(index, checkpoint_id, int(params["base_seed"]) + index),
                                           configs[checkpoint_id]))
            results(starting)
            playing = [lane for lane in lanes if lane.rollout is not None]
            if not playing:
                with sessions() as session:
                    if not wait or rollouts.stored(session, job_id) == episodes:
                        return
                time.sleep(1.0)  # others are playing the last ones
                continue
            ended = results([lane.step(action) for lane, action in zip(playing, policy_actions(models, playing, len(lanes)))])
            for lane in (lane for lane, done in zip(playing, ended) if done):
                if store_rollout(sessions, job_id, lane, worker):
                    with sessions() as session:
                        on_progress(rollouts.stored(session, job_id) / episodes)
    finally:
        for lane in lanes:
            lane.close()
