"""`vbt reproduce`: the paper's study run against the store, stage by stage, resumable.

    collect   scripted episodes of each protocol until its usable steps cover every dataset
              (on random scene seeds; scripted episodes already stored are reused)
    datasets  Success, Coverage+Success, Play+Success, VBT: equal train steps (vbt_core.study.plan)
    train     the paper's grid, `scale.seeds_of` seeds a model (a run resumes from its checkpoint)
    evaluate  one blinded A/B job over every checkpoint, its rollouts shared by worker processes
    analyse   Figs. 4-6's numbers (the key-step episodes are the VBT dataset's held-out ones)
    report    figures, results.json and REPORT.md in the study's folder

`state.json` in that folder records what each stage made (dataset versions, checkpoint ids,
the evaluation job), so a killed run picks up at the stage, the run and the rollout it had
reached. Everything is seeded from the study's seed; nothing depends on which process did what.
"""

from __future__ import annotations

import fcntl
import json
import math
import multiprocessing
import os
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.stats import ks_2samp, wasserstein_distance
from sqlalchemy import select

from app.db import rollouts
from app.db.datasets import create_dataset, usable_summaries
from app.db.evaluations import evaluation_results
from app.db.jobs import claim, finish, touch, worker_tag
from app.db.migrate import open_store
from app.db.models import Checkpoint, Dataset, Job
from app.db.queries import get_dataset
from app.services.analysis import (check_not_trained_on, episode_values, episodes_values, key_step_episodes,
                                   model_of, split_episode_q_values, split_q_values)
from app.services.collection import SCRIPTED_OPERATOR, collect_scripted, random_seeds
from app.services.evaluation import run_evaluation
from app.services.jobs import submit_job
from app.services.training import train_config, train_on_dataset
from app.settings import get_settings
from vbt_core.learn import ALGORITHMS
from vbt_core.learn.analysis import KEY_KINDS, calibration, histograms, key_step_values
from vbt_core.protocols.scripted import DEFAULT_MISS_MIX
from vbt_core.sim import ShirtGraspEnv, SimConfig
from vbt_core.study import figures
from vbt_core.study.claims import paper_claims
from vbt_core.study.folder import FIGURES
from vbt_core.study.intervals import distance_draws, fixed_rng
from vbt_core.study.plan import DATASETS, Scale, grid_of, kinds_of
from vbt_core.study.report import write_report

STAGES = ("collect", "datasets", "train", "evaluate", "analyse", "report")
LABEL_SOURCE = "simulator"  # no labelers in the loop: the simulator's ground truth
HISTOGRAM_MODELS = ("coverage-success/iql", "vbt/iql", "coverage-success/awac", "vbt/awac")
STEPS_PER_EPISODE_GUESS = 40
ProgressCallback = Callable[[str, float, str], None]  # (stage, share of it done, message)


@dataclass
class Study:
    database_url: str
    data_dir: Path
    scale: Scale
    out: Path
    seed: int = 0
    train_overrides: dict = field(default_factory=dict)  # TrainConfig fields: the levers
    only: tuple[str, ...] = ()  # the "dataset/algo" of GRID to run (none: all of it)
    workers: int = field(default_factory=lambda: os.cpu_count() or 1)
    on_progress: ProgressCallback = lambda stage, share, message: None

    def __post_init__(self) -> None:
        self.out = Path(self.out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.grid = grid_of(self.only)
        self.sessions = open_store(self.database_url)
        self.state = self._load_state()

    # -- state ------------------------------------------------------------------------------

    def _load_state(self) -> dict:
        path = self.out / "state.json"
        settings = {"scale": self.scale.to_dict(), "seed": self.seed, "train_overrides": self.train_overrides,
                    "only": list(self.only)}
        if not path.exists():
            return {**settings, "done": [], "datasets": {}, "checkpoints": {}, "timings": {}}
        state = json.loads(path.read_text())
        theirs = {k: state.get(k, []) for k in settings}  # studies from before --only ran the whole grid
        if theirs != settings:
            raise ValueError(f"out: {self.out} holds a study with other settings ({theirs}); "
                             f"resume it with those or choose another --out")
        return state

    def _save_state(self) -> None:
        tmp = self.out / "state.json.tmp"
        tmp.write_text(json.dumps(self.state, indent=1))
        tmp.replace(self.out / "state.json")  # atomic: a kill never leaves half a file

    def run(self, until: str | None = None) -> Path | None:
        """Run every stage not yet done, up to and including `until`; the report's path once
        the last stage is done."""
        if until is not None and until not in STAGES:
            raise ValueError(f"until: expected one of {', '.join(STAGES)}, got {until!r}")
        with (self.out / "lock").open("w") as lock:
            try:  # one study per folder: two would both write state.json and train the same runs
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise ValueError(f"out: another vbt reproduce is running in {self.out}; wait for it "
                                 "or stop it (it resumes)") from None
            self.state = self._load_state()  # as the last holder left it
            return self._run_stages(until)

    def _run_stages(self, until: str | None) -> Path | None:
        for stage in STAGES:
            if stage not in self.state["done"]:
                start = time.perf_counter()
                self.on_progress(stage, 0.0, "starting")
                getattr(self, stage)()
                self.state["timings"][stage] = self.state["timings"].get(stage, 0.0) + time.perf_counter() - start
                self.state["done"].append(stage)
                self._save_state()
                self.on_progress(stage, 1.0, "done")
            if stage == until:
                return None
        return self.out / "REPORT.md"

    # -- stages -----------------------------------------------------------------------------

    def collect(self) -> None:
        needed = self.scale.steps_needed(kinds_of(self.grid))
        jobs = [(self.database_url, protocol, steps, self.scale.image_size) for protocol, steps in needed.items()]
        workers = min(self.workers, len(jobs))
        if workers <= 1:
            for job in jobs:
                collect_until(*job)
        else:
            with _pool(workers) as pool:
                for future in [pool.submit(collect_until, *job) for job in jobs]:
                    future.result()

    def datasets(self) -> None:
        for kind in kinds_of(self.grid):
            mix = DATASETS[kind]
            if kind in self.state["datasets"]:
                continue
            name = f"study-{self.scale.name}-{kind}"
            request = {"mix": mix, "steps": self.scale.total_steps(kind), "holdout": self.scale.holdout(kind),
                       "seed": self.seed, "label_source": LABEL_SOURCE, "operator": SCRIPTED_OPERATOR}
            with self.sessions.begin() as session:
                # The same request drawn before (by a study with other seeds or levers): reuse
                # it, and with it every run already trained on it.
                dataset = same_dataset(session, name, request) or create_dataset(session, name, **request)
                self.state["datasets"][kind] = {"name": dataset.name, "version": dataset.version, **{
                    k: dataset.spec[k] for k in ("train_steps", "train_episodes", "heldout_steps", "heldout_episodes")}}
            self._save_state()

    def train(self) -> None:
        """Every run of the grid not registered yet, `workers` at a time, each process on its
        own share of the cores: on 2 cores, two one-thread runs side by side made 1.48x the
        grad steps per second of one run on both (bench/seeds.py; jax.vmap over seeds made
        0.55x: XLA's CPU convolutions batched over parameters are grouped convolutions)."""
        grid, done = [(kind, algo, s) for kind, algo in self.grid for s in range(self.scale.seeds_of(kind, algo))], self.state["checkpoints"]
        key = "{}/{}/{}".format
        runs = sorted((run for run in grid if key(*run) not in done),
                      key=lambda run: not ALGORITHMS[run[1]].learns_q)  # the long runs first
        total = len(runs)
        with _pool(min(self.workers, max(1, total)), threads=max(1, (os.cpu_count() or 1) // self.workers)) as pool:
            futures = {pool.submit(train_run, self.database_url, self.data_dir, self.state["datasets"][kind],
                                   self.train_config(algo, s)): key(kind, algo, s) for kind, algo, s in runs}
            for i, future in enumerate(as_completed(futures)):
                done[futures[future]] = future.result()
                self._save_state()
                self.on_progress("train", (i + 1) / total, f"{futures[future]} trained ({i + 1} of {total})")
        self.state["checkpoints"] = {key(*run): done[key(*run)] for run in grid}  # grid order, however they finished

    def train_config(self, algo: str, seed_index: int):
        return train_config({"algo": algo, "steps": self.scale.grad_steps, "preset": self.scale.preset,
                             "seed": self.seed * 1000 + seed_index, **self.train_overrides})

    def evaluate(self) -> None:
        ids = list(self.state["checkpoints"].values())
        if "evaluation_job" not in self.state:
            with self.sessions.begin() as session:
                # scenes and assignment drawn at random and stored in the job, as for any A/B job:
                # from the study's seed (public, 0 by default) a labeler could derive which
                # policy played a rollout
                job = submit_job(session, "evaluate", {"checkpoint_ids": ids, "episodes": self.scale.rollouts_per_seed * len(ids)})
                self.state["evaluation_job"] = job.id
            self._save_state()
        run_evaluation_job(self.sessions, self.database_url, self.state["evaluation_job"], self.workers,
                           lambda share: self.on_progress("evaluate", share, f"{share:.0%} of the rollouts"))

    def analyse(self) -> None:
        results = {"settings": self.settings(), "table": self.table(), "timings": self.state["timings"]}
        results["key_steps"], results["curves"] = self.key_steps()
        results["histograms"] = self.histograms()
        (self.out / "results.json").write_text(json.dumps(results, indent=1))

    def report(self) -> None:
        results = json.loads((self.out / "results.json").read_text())
        results["timings"] = {**self.state["timings"]}
        drawn = {"table": (figures.success_rates, results["table"]), "curves": (figures.value_curves, results["curves"]),
                 "key_steps": (figures.key_step_bars, results["key_steps"]),
                 "calibration": (figures.calibration_curves, results["key_steps"].get("calibration", {})),
                 "histograms": (figures.q_histograms, results["histograms"])}
        paths = {name: draw(data, self.out / FIGURES[name]) for name, (draw, data) in drawn.items()
                 if (data["models"] if name == "key_steps" else data)}  # a study of some models: what it has
        claims = paper_claims(results)
        results["claims"] = claims
        (self.out / "results.json").write_text(json.dumps(results, indent=1))
        write_report(self.out, results, claims, {k: p.name for k, p in paths.items()})

    # -- what analyse reads -----------------------------------------------------------------

    def settings(self) -> dict:
        return {"scale": self.scale.to_dict(), "seed": self.seed, "label_source": LABEL_SOURCE,
                "train": self.train_config("iql", 0).to_dict(), "train_overrides": self.train_overrides,
                "vbt_miss_mix": DEFAULT_MISS_MIX,
                "only": list(self.only),
                "datasets": self.state["datasets"]}

    def models(self, with_q: bool = False) -> dict[str, list[int]]:
        """"dataset/algo" -> its checkpoint ids, seed by seed, in the grid's order."""
        grouped: dict[str, list[int]] = {}
        for key, checkpoint_id in self.state["checkpoints"].items():
            kind, algo, _ = key.split("/")
            if not with_q or ALGORITHMS[algo].learns_q:
                grouped.setdefault(f"{kind}/{algo}", []).append(checkpoint_id)
        return grouped

    def table(self) -> list[dict]:
        """Table 1: every model's A/B success rate, seeds pooled, each seed's beside it."""
        with self.sessions() as session:
            by_checkpoint = {r["checkpoint_id"]: r for r in evaluation_results(session, self.state["evaluation_job"])}
        table = []
        for model, ids in self.models().items():
            seeds = [{"seed": by_checkpoint[i]["seed"], "checkpoint_id": i, "rollouts": by_checkpoint[i]["episodes"],
                      "successes": round(by_checkpoint[i]["sim_success_rate"] * by_checkpoint[i]["episodes"]),
                      "rate": by_checkpoint[i]["sim_success_rate"]} for i in ids]
            n, k = sum(s["rollouts"] for s in seeds), sum(s["successes"] for s in seeds)
            table.append({"model": model, "rollouts": n, "successes": k, "rate": k / n,
                          "se": math.sqrt((k / n) * (1 - k / n) / n), "seeds": seeds})
        return table

    def key_steps(self) -> tuple[dict, dict]:
        """Fig. 5's numbers (each model's Q and V averaged over its seeds, then mean +- s.e.
        over the VBT dataset's held-out episodes), each seed's Q - V at every key step of
        those episodes (the gap claims' intervals resample both), each model's calibration
        against the realised return G over the same episodes, and Fig. 4's curves (seed 0,
        the first of those episodes)."""
        vbt = self.state["datasets"]["vbt"]
        models = self.models(with_q=True)
        with self.sessions() as session:
            key_steps = key_step_episodes(session, get_dataset(session, vbt["name"], vbt["version"]))
            ids = list(key_steps)
            if not ids:
                raise ValueError("vbt: the held-out split holds no episode with all three key events")
            checkpoints = {i: session.get(Checkpoint, i) for group in models.values() for i in group}
            check_not_trained_on(session, list(checkpoints.values()), ids, "key-step episodes")
            summary, gaps, calibrated, curves = {}, {}, {}, {}
            for model, group in models.items():
                per_seed = episodes_values(session, [model_of(checkpoints[i]) for i in group], ids)
                mean = {e: tuple(np.mean([values[e][part] for values in per_seed], axis=0) for part in (0, 1, 2))
                        for e in ids}
                summary[model] = key_step_values(mean, key_steps)
                seed_gaps = [key_step_gaps(values, key_steps) for values in per_seed]
                gaps[model] = {kind: [seed[kind] for seed in seed_gaps] for kind in KEY_KINDS}
                calibrated[model] = calibration(mean, key_steps)
                curves[model] = episode_values(session, checkpoints[group[0]], ids[0])
        return {"episodes": len(ids), "episode_ids": ids, "models": summary, "per_seed": gaps,
                "calibration": calibrated}, curves

    def histograms(self) -> dict:
        """Fig. 6: seed 0's Q on its training and held-out transitions, with distances, and
        W1_REPS replicates of the Wasserstein-1 distance, each split's episodes resampled.
        The replicates themselves are kept (not the per-episode Q they came from): the
        overfit claim only subtracts two models' replicates, and they are a few thousand
        floats where the Q of every transition would be the datasets' size."""
        models, out, rng = self.models(with_q=True), {}, fixed_rng()
        with self.sessions() as session:
            for model in (m for m in HISTOGRAM_MODELS if m in models):
                checkpoint = session.get(Checkpoint, models[model][0])
                q, episodes = split_q_values(session, checkpoint), split_episode_q_values(session, checkpoint)
                draws = distance_draws(episodes["train"], episodes["heldout"], wasserstein_distance, rng)
                out[model] = {**histograms(q, bins=30), "w1": float(wasserstein_distance(q["train"], q["heldout"])),
                              "w1_draws": draws.tolist(), "ks": float(ks_2samp(q["train"], q["heldout"]).statistic)}
        return out


def key_step_gaps(values: dict[int, tuple], key_steps: dict[int, dict[str, int]]) -> dict[str, list[float]]:
    """Per key kind, one seed's Q - V at each episode's key step (in `key_steps`' order), the
    step read as key_step_values reads it."""
    gaps: dict[str, list[float]] = {kind: [] for kind in KEY_KINDS}
    for episode, steps in key_steps.items():
        q, v, _ = values[episode]
        for kind, step in steps.items():
            t = min(step, len(q) - 1)  # an event may sit on the observation after the last action
            gaps[kind].append(float(q[t] - v[t]))
    return gaps


# -- work done in worker processes ----------------------------------------------------------

def _pool(workers: int, threads: int | None = None) -> ProcessPoolExecutor:
    """Worker processes (spawned: JAX's and MuJoCo's threads do not survive fork), each
    limited to `threads` compute threads if given."""
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_limit_threads, initargs=(threads,))


def _limit_threads(threads: int | None) -> None:
    # Read when JAX starts its CPU backend, at the first computation: in time here.
    if threads is not None:
        os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_cpu_multi_thread_eigen=false "
                                   f"intra_op_parallelism_threads={threads}").strip()


def train_run(database_url: str, data_dir: Path, dataset: dict, config) -> int:
    """Train (or resume, or find finished) one run of the grid; its checkpoint's id."""
    checkpoint = train_on_dataset(open_store(database_url), data_dir, dataset["name"], config,
                                  version=dataset["version"])
    return checkpoint.id


def usable_steps(sessions, protocol: str) -> tuple[int, int]:
    """(usable steps, usable episodes) of the scripted operator's `protocol` episodes."""
    with sessions() as session:
        usable = usable_summaries(session, [protocol], LABEL_SOURCE, SCRIPTED_OPERATOR)
    return sum(e.num_steps for e in usable), len(usable)


def collect_until(database_url: str, protocol: str, steps: int, image_size: int) -> None:
    """Record scripted `protocol` episodes on random scene seeds (collection.py says why) until
    the usable ones hold `steps` steps (5% over, so that the whole-episode draw can meet its
    budget)."""
    sessions = open_store(database_url)
    env = ShirtGraspEnv(SimConfig(image_height=image_size, image_width=image_size))
    target = math.ceil(steps * 1.05)
    try:
        while True:
            have, episodes = usable_steps(sessions, protocol)
            if have >= target:
                return
            per_episode = have / episodes if episodes else STEPS_PER_EPISODE_GUESS
            more = max(1, math.ceil((target - have) / per_episode))
            for _ in collect_scripted(sessions, env, protocol, random_seeds(more)):
                pass
    finally:
        env.close()


def _evaluation_helper(database_url: str, job_id: int, helper: str, worker: str, attempt: int) -> None:
    """One process's share of the job's rollouts, claimed one at a time as `helper`."""
    sessions = open_store(database_url)
    with sessions() as session:
        params = session.get(Job, job_id).params

    def check() -> None:  # the parent's claim still holds (not cancelled, not taken over)
        with sessions() as session:
            job = session.get(Job, job_id)
            if (job.status, job.worker, job.attempt) != ("running", worker, attempt):
                raise RuntimeError(f"job {job_id}: no longer this study's ({job.status})")

    # Waiting: a resumed study finds its killed processes' claims, free again once they lapse.
    settings = get_settings()
    run_evaluation(sessions, job_id, params, on_progress=lambda share: None, check=check, worker=helper,
                   claim_timeout_s=rollouts.claim_timeout_s(settings), batch=settings.evaluate_batch)


def run_evaluation_job(sessions, database_url: str, job_id: int, workers: int,
                       on_progress: Callable[[float], None], timeout_s: float = 30.0) -> None:
    """Claim evaluation job `job_id` and play its rollouts in `workers` processes, each
    claiming the next free one, heartbeating meanwhile; a job another worker holds is waited
    for, a done one skipped."""
    while True:
        with sessions() as session:
            status = session.get(Job, job_id).status
        if status == "done":
            return
        if status in ("failed", "cancelled"):
            raise RuntimeError(f"evaluate: job {job_id} is {status}; delete state.json's evaluation_job to redo it")
        job = claim(sessions, worker_tag(), timeout_s, job_id=job_id)
        if job is not None:
            break
        time.sleep(1.0)  # held by a live claim: a worker is running it, or a killed study's claim lapses
    stop = threading.Event()
    total = int(job.params["episodes"])

    def beat() -> None:
        while not stop.wait(2.0):
            with sessions() as session:
                done = rollouts.stored(session, job_id)
            touch(sessions, job, progress=done / total)
            on_progress(done / total)

    beater = threading.Thread(target=beat, daemon=True)
    beater.start()
    try:
        count = max(1, min(workers, total))
        with _pool(count, threads=max(1, (os.cpu_count() or 1) // count)) as pool:
            for future in [pool.submit(_evaluation_helper, database_url, job_id, f"{job.worker}/{k}", job.worker,
                                       job.attempt) for k in range(count)]:
                future.result()
        finish(sessions, job, "done")
    finally:
        stop.set()
        beater.join()



def same_dataset(session, name: str, request: dict) -> Dataset | None:
    """The newest version of `name` drawn by exactly `request` (create_dataset's arguments)."""
    for dataset in session.scalars(select(Dataset).where(Dataset.name == name).order_by(Dataset.version.desc())):
        spec = dataset.spec
        if dataset.label_source == request["label_source"] and all(
                spec.get(k) == request[k] for k in ("mix", "steps", "holdout", "seed", "operator")):
            return dataset
    return None
