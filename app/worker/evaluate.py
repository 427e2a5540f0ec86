"""The `evaluate` job: blinded A/B rollouts. Episode i of job J runs the policy
`assignment[i]` (uniform over the named checkpoints, drawn from the job's seed, so a job
claimed again makes the same choices) in ShirtGraspEnv on scene seed `base_seed + i`. Each
rollout is stored as an `evaluation` episode of the user "evaluator" and queued for labeling
with kind "evaluation"; which policy ran lives only in `evaluation_episodes`."""

from __future__ import annotations

import numpy as np
from sqlalchemy import select, update

from app.db.labels import enqueue
from app.db.models import EVALUATION_PROTOCOL, Checkpoint, Episode, EvaluationEpisode, LabelRequest
from app.db.queries import dataset_episode_ids, get_dataset
from app.db.recorder import EpisodeRecorder
from app.worker.context import JobContext
from vbt_core.learn import PolicyRunner, load_model
from vbt_core.protocols.events import ToggleClassifier
from vbt_core.sim import ShirtGraspEnv, SimConfig

EVALUATOR = "evaluator"


def assignment(seed: int, num_policies: int, episodes: int) -> np.ndarray:
    """Which policy (index into the job's checkpoints) runs each episode: uniform, seeded."""
    return np.random.default_rng(seed).integers(num_policies, size=episodes)


class RecordingEnv:
    """ShirtGraspEnv that stores every step as it happens, as collection does, with the key
    events the policy's gripper toggles turn out to be (so Q and V can be read at them)."""

    def __init__(self, env: ShirtGraspEnv, recorder: EpisodeRecorder):
        self.env, self.recorder = env, recorder

    def reset(self, seed: int) -> dict:
        obs = self.env.reset(seed=seed)
        self.events = ToggleClassifier()
        self.recorder.start(EVALUATION_PROTOCOL, EVALUATOR, seed, self.env.config.to_dict(), obs)
        return obs

    def step(self, action: dict):
        obs, reward, terminated, truncated, info = self.env.step(action)
        new = self.events.observe(self.recorder.num_steps, int(action["gripper"]), float(obs["ee_pos"][2]),
                                  bool(info["grasped"]), float(info["lift_fraction"]))
        if terminated or truncated:
            new += self.events.finish()
        self.recorder.record_step(action, reward, terminated, truncated, obs, info, "policy",
                                  self.env.get_state().physics, [(e.step, e.kind) for e in new])
        return obs, reward, terminated, truncated, info


def sim_config_of(session, checkpoint: Checkpoint) -> SimConfig:
    """The simulator the checkpoint's training data came from (camera size above all)."""
    dataset = get_dataset(session, checkpoint.dataset, checkpoint.dataset_version)
    first = dataset_episode_ids(session, dataset.id, "train")[0]
    return SimConfig.from_dict(session.get(Episode, first).sim_config)


def run_evaluation(ctx: JobContext) -> None:
    params, job = ctx.job.params, ctx.job
    ids, episodes = [int(i) for i in params["checkpoint_ids"]], int(params["episodes"])
    picks = assignment(int(params["seed"]), len(ids), episodes)
    with ctx.sessions() as session:
        checkpoints = {i: session.get(Checkpoint, i) for i in ids}
        done = set(session.scalars(select(EvaluationEpisode.index).where(EvaluationEpisode.job_id == job.id)))
        config = sim_config_of(session, checkpoints[ids[0]])
    models = {i: load_model(c.path, c.step) for i, c in checkpoints.items()}
    recorder = EpisodeRecorder(ctx.sessions)
    env = RecordingEnv(ShirtGraspEnv(config), recorder)
    for index in range(episodes):
        if index in done:
            continue
        ctx.check()
        checkpoint_id, seed = ids[int(picks[index])], int(params["base_seed"]) + index
        rollout = PolicyRunner(models[checkpoint_id], env).run(seed)
        episode_id = recorder.episode_id
        last = rollout.infos[-1]
        recorder.finish("complete", success=bool(last.get("success", False)),
                        lift_fraction=float(last.get("lift_fraction", 0.0)))
        with ctx.sessions.begin() as session:
            session.add(EvaluationEpisode(job_id=job.id, index=index, episode_id=episode_id,
                                          checkpoint_id=checkpoint_id, seed=seed))
            enqueue(session, [episode_id], kind="evaluation")
            # The server's queue refresh may have queued it first, as a collection episode.
            session.execute(update(LabelRequest).where(LabelRequest.episode_id == episode_id)
                            .values(kind="evaluation"))
        ctx.report(progress=(index + 1) / episodes)
