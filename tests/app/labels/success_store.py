"""A store for the success model's tests: episodes whose final frames show a bright square
exactly when the simulator said success, three labelers' votes on most of them (two
majorities wrong on purpose), and the `success` job run by a real worker loop."""

from __future__ import annotations

import numpy as np

from app.auth import add_user
from app.db.jobs import create_job
from app.db.label_queue import MAX_SKIPS, enqueue, next_request
from app.db.models import User
from app.db.recorder import EpisodeRecorder
from app.db.votes import cast_vote
from app.services.jobs import success_params
from app.settings import Settings
from app.worker.loop import work
from vbt_core.protocols.runner import StepRecord

SIZE = 32


def frame(rng: np.random.Generator, success: bool) -> dict:
    """Noise; a success shows a bright 12 x 12 square somewhere in each camera."""
    images = {camera: rng.integers(0, 120, (SIZE, SIZE, 3), dtype=np.uint8) for camera in ("wrist", "overhead")}
    if success:
        for image in images.values():
            y, x = rng.integers(0, SIZE - 12, 2)
            image[y:y + 12, x:x + 12] = 250
    return {**images, "ee_pos": np.zeros(3, np.float32), "gripper_closed": 0}


def record(sessions, rng: np.random.Generator, success: bool, protocol: str = "success") -> int:
    recorder = EpisodeRecorder(sessions, "scripted")
    episode_id = recorder.start(protocol, int(rng.integers(2**31)), {"image_height": SIZE, "image_width": SIZE},
                                frame(rng, False))
    for i in range(3):
        last = i == 2
        action = {"dx": 0.0, "dy": 0.0, "dz": 0.01, "gripper": 1, "terminate": int(last)}
        recorder.record(StepRecord(i, action, frame(rng, success and last), 1.0 if last and success else 0.0,
                                   last, False, {}, "succeed", (), np.zeros(4)))
    recorder.finish("complete", success=success, lift_fraction=0.9 if success else 0.1, conforms=True)
    return episode_id


def build(sessions, decided: int = 48, undecided: int = 12, wrong: int = 2) -> dict:
    """{"truth": {episode id: success}, "decided": ids voted on, "wrong": the ids whose
    majority is wrong (2 of 3 labelers misjudge them), "undecided": ids with no votes}."""
    rng = np.random.default_rng(0)
    truth = {}
    for i in range(decided + undecided):
        success = bool(i % 2)
        truth[record(sessions, rng, success)] = success
    ids = list(truth)
    with sessions() as session:
        names = [f"labeler-{k}" for k in range(3)]
        for name in names:
            add_user(session, name, "labeler")
        enqueue(session)
        labelers = [session.query(User).filter_by(name=name).one() for name in names]
        for n, episode_id in enumerate(ids[:decided]):
            for k, labeler in enumerate(labelers):
                vote = truth[episode_id] if not (n < wrong and k < 2) else not truth[episode_id]
                cast_vote(session, episode_id, labeler, vote)
        session.commit()
    return {"truth": truth, "decided": ids[:decided], "wrong": ids[:wrong], "undecided": ids[decided:]}


def train(sessions, data_dir, steps: int = 150) -> int:
    """Queue a success job and run it with the worker's own loop; returns the job's id."""
    with sessions() as session:
        job = create_job(session, "success", success_params(session, {"steps": steps, "members": 2}))
        session.commit()
        job_id = job.id
    settings = Settings(data_dir=data_dir, worker_kinds="success")
    assert work(sessions, settings, once=True) == 1
    return job_id


def serve_order(sessions, labeler: str, uncertainty_first: bool = True) -> list[int]:
    """The episodes `labeler` would be served, in order (skipping each in turn, voting on none)."""
    order, skip = [], []
    with sessions() as session:
        user = session.query(User).filter_by(name=labeler).one()
        while (request := next_request(session, user, skip, uncertainty_first)) is not None and len(skip) < MAX_SKIPS:
            order.append(request.episode_id)
            skip.append(request.key)
        session.rollback()
    return order
