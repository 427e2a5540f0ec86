"""`vbt bench analysis [--steps 10000]`: peak memory of the research endpoints that read a whole
dataset, the train/held-out Q histograms and the key-step summary, over a 10,000-step dataset
of real 96x96 frames. Prints JSON.

The episodes are bench/store.py's (real simulator frames and states, replayed into the store
as 100-step episodes); the dataset holds half of them out, and those held-out ones are marked
VBT episodes with a missed grasp, a recovery and a successful grasp at steps 10, 20 and 30, so
that the key-step summary reads every one of them. The checkpoint is a 2-step IQL run of the
default `small` preset (memory does not depend on what it learned). Each measurement runs in a
fresh process: its resident memory after loading the model and computing once on one episode
(the baseline: JAX, MuJoCo, the compiled model), then its highest while the endpoint computes
(sampled every 5 ms); the growth is the endpoint's. Fails if a growth reaches 500 MB, or if the values do not cover
every transition."""

from __future__ import annotations

import argparse
import json
import os
import resource
import runpy
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

from sqlalchemy import select, update

from app.db.datasets import create_dataset
from app.db.migrate import open_store
from app.db.models import Checkpoint, Dataset, DatasetEpisode, Episode, KeyEvent
from app.services.training import train_config, train_on_dataset
from vbt_core.sim import SimConfig

STORE_BENCH = runpy.run_path(str(Path(__file__).with_name("store.py")))
LIMIT_MB = 500
KEY_STEPS = {"missed_grasp": 10, "recovery_open": 20, "successful_grasp": 30}


def make_store(root: Path, total: int) -> str:
    url = f"sqlite:///{root / 'vbt.db'}"
    config = SimConfig()
    observations, states, _ = STORE_BENCH["simulate"](config, seeds=3, steps=30)
    sessions = open_store(url)
    STORE_BENCH["record"](sessions, config, observations, states, total)
    with sessions.begin() as session:
        dataset = create_dataset(session, "bench", {STORE_BENCH["PROTOCOL"]: 1.0}, total, holdout=0.5)
        held_out = list(session.scalars(select(DatasetEpisode.episode_id).where(
            DatasetEpisode.dataset_id == dataset.id, DatasetEpisode.split == "heldout")))
        session.execute(update(Episode).where(Episode.id.in_(held_out)).values(protocol="vbt"))
        session.add_all(KeyEvent(episode_id=e, step=step, kind=kind) for e in held_out for kind, step in KEY_STEPS.items())
    train_on_dataset(sessions, root, "bench", train_config({"algo": "iql", "steps": 2, "batch_size": 8}))
    sessions.kw["bind"].dispose()
    return url


def rss_mb() -> float:
    with open("/proc/self/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith("VmRSS:")) / 1024


def measure(url: str, what: str) -> None:
    """In this (fresh) process: the resident memory once the model is loaded and has run on
    one episode, then its highest while `what` runs (sampled every 5 ms); prints them."""
    from app.services import analysis

    sessions = open_store(url)
    with sessions() as session:
        checkpoint = session.scalar(select(Checkpoint))
        first = session.scalar(select(DatasetEpisode.episode_id).limit(1))
        analysis.episodes_values(session, [analysis.model_of(checkpoint)], [first])
        baseline, peak, done = rss_mb(), [0.0], threading.Event()
        max_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

        def sample() -> None:
            while not done.wait(0.005):
                peak[0] = max(peak[0], rss_mb())

        sampler = threading.Thread(target=sample)
        sampler.start()
        if what == "q-histogram":
            q = analysis.split_q_values(session, checkpoint)
            covered = len(q["train"]) + len(q["heldout"])
        else:
            [summary] = analysis.key_step_comparison(session, [checkpoint])
            covered = summary["episodes"] * STORE_BENCH["EPISODE_STEPS"]
        done.set()
        sampler.join()
    print(json.dumps({"baseline_mb": round(baseline), "peak_mb": round(max(peak[0], rss_mb())),
                      "process_max_before_mb": round(max_before),
                      "process_max_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024),
                      "covered_steps": covered}))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--measure", nargs=2, metavar=("URL", "WHAT"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.measure:
        return measure(*args.measure)
    total = args.steps // STORE_BENCH["EPISODE_STEPS"] * STORE_BENCH["EPISODE_STEPS"]
    root = Path(tempfile.mkdtemp(prefix="vbt-bench-analysis-"))
    os.environ["VBT_DATA_DIR"] = str(root)  # the artifact store's root, for this process and the measured ones
    url = make_store(root, total)
    sessions = open_store(url)
    with sessions() as session:
        held_out = session.scalar(select(Dataset.spec)).get("heldout_steps")
    out = {"steps": total, "image": [96, 96], "chunk_episodes": None, "limit_mb": LIMIT_MB}
    for what, expected in (("q-histogram", total), ("key-steps", held_out)):
        done = subprocess.run([sys.executable, __file__, "--measure", url, what], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        result = json.loads(done.stdout.strip().splitlines()[-1])
        assert result["covered_steps"] == expected, f"{what}: every transition ({result['covered_steps']} of {expected})"
        out[what] = {**result, "growth_mb": result["peak_mb"] - result["baseline_mb"]}
        assert out[what]["growth_mb"] < LIMIT_MB, out
    from app.services.analysis import CHUNK_EPISODES

    out["chunk_episodes"] = CHUNK_EPISODES
    print(json.dumps(out))


if __name__ == "__main__":
    main()
