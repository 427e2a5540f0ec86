"""`vbt bench success [--episodes 100] [--error 0.1]`: what the success model saves; prints JSON.

1. A scripted store: `--episodes` episodes of every collection protocol (scene seeds from
   `--seed`), recorded through the product (services/collection.py) into a new SQLite file.
2. Simulated labelers, each vote wrong with probability `--error` (independently): three of
   them vote, through the product's queue in random order, on a random `--labelled` share of
   the episodes.
3. The `success` job, run by the worker's loop, trains on those majorities (twice: the second
   fit without the majorities the first contradicts confidently, `left_out`). Printed: its
   out-of-fold accuracy against the simulator's truth and against the majority.
4. Wrong majorities surfaced: of the decided episodes whose majority contradicts the
   simulator, the share among the first k model_vs_label flags, most confident first (k: the
   number of wrong majorities, and 10).
5. Votes saved: the rest of the episodes (the pool, which the model predicted but no one
   voted on) are labelled by three fresh simulated labelers through the queue, once in random
   order (VBT_LABEL_QUEUE_UNCERTAINTY_FIRST off) and once uncertainty-first, each on its own
   copy of the store. After every vote, an episode's label is its majority once decided, the
   model's prediction before; `correct` is the share of the pool whose label matches the
   simulator. For the share random order reaches at 25%, 50% and 75% of the votes a full
   pass takes, the votes uncertainty-first needs to reach it (null while random order is
   still at the model's own share: nothing to reach).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sqlite3
import tempfile
import time
from pathlib import Path

import numpy as np
from sqlalchemy import select

from app.auth import add_user
from app.db.jobs import create_job
from app.db.label_queue import enqueue, next_request
from app.db.migrate import open_store
from app.db.models import Episode, EpisodeFlag, SuccessModel, User
from app.db.success_models import predictions
from app.db.votes import cast_vote, majority_labels
from app.services.collection import collect_scripted
from app.services.jobs import success_params
from app.settings import Settings
from app.worker.loop import work
from vbt_core.protocols import COLLECTION_PROTOCOLS
from vbt_core.sim import ShirtGraspEnv, SimConfig

LABELERS = 3


def label_all(sessions, names: list[str], truth: dict[int, bool], error: float, rng: np.random.Generator,
              uncertainty_first: bool, on_vote=None) -> int:
    """Labelers `names` take turns asking the queue for their next item and voting on it
    (wrong with probability `error`) until it has nothing open to any of them; returns votes."""
    cast = 0
    with sessions() as session:
        active = [session.scalar(select(User).where(User.name == n)) for n in names]
        while active:
            for user in list(active):
                request = next_request(session, user, (), uncertainty_first)
                if request is None:
                    active.remove(user)
                    continue
                correct = bool(rng.random() >= error)
                cast_vote(session, request.episode_id, user, truth[request.episode_id] == correct)
                session.commit()
                cast += 1
                if on_vote is not None:
                    on_vote(session, request.episode_id)
    return cast


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100, help="per collection protocol")
    parser.add_argument("--labelled", type=float, default=0.5, help="share voted on before training")
    parser.add_argument("--error", type=float, default=0.1, help="each simulated vote's chance of being wrong")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=None, help="the success model's gradient steps per model")
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    folder = Path(tempfile.mkdtemp(prefix="vbt-bench-success-"))
    start = time.perf_counter()
    sessions = open_store(f"sqlite:///{folder / 'vbt.db'}")
    env = ShirtGraspEnv(SimConfig())
    for n, protocol in enumerate(COLLECTION_PROTOCOLS):
        first = args.seed * 100_000 + n * 10_000
        for _ in collect_scripted(sessions, env, protocol, range(first, first + args.episodes)):
            pass
    env.close()
    collected = time.perf_counter() - start
    with sessions() as session:
        truth = dict(session.execute(select(Episode.id, Episode.success)).all())
        names = [f"sim-{k}" for k in range(2 * LABELERS)]
        for name in names:
            add_user(session, name, "labeler")
        session.commit()
    ids = sorted(truth)
    labelled = set(rng.choice(ids, int(round(args.labelled * len(ids))), replace=False).tolist())
    pool = set(ids) - labelled
    with sessions() as session:  # the queue holds the labelled share only, until the model is trained
        enqueue(session, sorted(labelled))
        session.commit()
    first_votes = label_all(sessions, names[:LABELERS], truth, args.error, rng, uncertainty_first=False)
    assert first_votes == LABELERS * len(labelled)

    with sessions() as session:
        create_job(session, "success", success_params(session, {} if args.steps is None else {"steps": args.steps}))
        session.commit()
    trained = time.perf_counter()
    assert work(sessions, Settings(data_dir=folder / "data", worker_kinds="success"), once=True) == 1
    trained = time.perf_counter() - trained
    with sessions() as session:
        model = session.scalar(select(SuccessModel))
        assert model is not None, "the success job failed"
        metrics = model.metrics
        majority = majority_labels(session, list(labelled))
        p = predictions(session)
        wrong = {e for e, m in majority.items() if m != truth[e]}
        flagged = sorted(set(session.scalars(select(EpisodeFlag.episode_id).where(EpisodeFlag.name == "model_vs_label"))),
                         key=lambda e: -abs(p[e] - 0.5))
    assert model.trained_on == len(labelled) and metrics["simulator_compared"] == len(labelled)
    with sessions() as session:
        enqueue(session, sorted(pool))
        session.commit()
    surfaced = {k: (sum(e in wrong for e in flagged[:k]) / min(k, len(wrong)) if wrong else None)
                for k in (len(wrong), 10) if k}

    full = LABELERS * len(pool)
    curves = {}
    for order in ("random", "uncertainty_first"):
        copy = folder / f"{order}.db"
        with sqlite3.connect(folder / "vbt.db") as source, sqlite3.connect(copy) as target:
            source.backup(target)  # WAL and all
        copied = open_store(f"sqlite:///{copy}")
        pool_votes = dict.fromkeys(pool, 0)
        correct_now = [sum((p[e] > 0.5) == truth[e] for e in pool)]

        def on_vote(session, episode_id, pool_votes=pool_votes, correct_now=correct_now):
            pool_votes[episode_id] += 1
            if pool_votes[episode_id] == LABELERS:  # decided: the majority replaces the model's label
                label = majority_labels(session, [episode_id])[episode_id]
                correct_now.append(correct_now[-1] - ((p[episode_id] > 0.5) == truth[episode_id])
                                   + (label == truth[episode_id]))
            else:
                correct_now.append(correct_now[-1])

        votes = label_all(copied, names[LABELERS:], truth, args.error, np.random.default_rng(args.seed + 1),
                          order == "uncertainty_first", on_vote)
        assert votes == full and len(correct_now) == full + 1
        curves[order] = np.array(correct_now) / len(pool)
        copied.kw["bind"].dispose()
    needed = {}
    for share in (0.25, 0.5, 0.75):
        budget = int(round(share * full))
        target = curves["random"][budget]
        # Where random order has not yet bettered the model's own labels there is nothing to
        # reach (0 votes would "save" 100%): null.
        reached = (int(np.argmax(curves["uncertainty_first"] >= target - 1e-12))
                   if target > curves["random"][0] + 1e-12 else None)
        needed[f"{int(share * 100)}%"] = {"random_votes": budget, "correct_share": round(float(target), 4),
                                          "uncertainty_first_votes": reached,
                                          "votes_saved": round(1 - reached / budget, 3) if budget and reached is not None
                                          else None}
    sessions.kw["bind"].dispose()
    shutil.rmtree(folder, ignore_errors=True)
    print(json.dumps({
        "episodes": len(ids), "per_protocol": args.episodes, "labelled": len(labelled), "pool": len(pool),
        "labeler_error": args.error, "successes": int(sum(truth.values())),
        "held_out": {"accuracy_vs_simulator": metrics["accuracy_vs_simulator"],
                     "accuracy_vs_majority": metrics["accuracy_vs_majority"],
                     "majority_vs_simulator": metrics["majority_vs_simulator"], "n": metrics["simulator_compared"]},
        "model_on_pool": {"accuracy_vs_simulator": round(float(curves["random"][0]), 4)},
        "wrong_majorities": len(wrong), "left_out": metrics["left_out"], "flags": len(flagged),
        "wrong_majorities_in_first_k_flags": {str(k): v for k, v in surfaced.items()},
        "votes_to_match_random_order": needed,
        "correct_share_at_each_tenth_of_the_votes": {
            order: [round(float(curve[round(i * full / 10)]), 4) for i in range(11)] for order, curve in curves.items()},
        "seconds": {"collect": round(collected, 1), "train": round(trained, 1),
                    "total": round(time.perf_counter() - start, 1)},
    }, indent=2))


if __name__ == "__main__":
    main()
