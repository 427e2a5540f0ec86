"""Does IQL's critic learn which action was the mistake? Low-dimensional IQL on the scripted
VBT data of each miss mode, where the true returns are known.

Collects scripted episodes in the simulator (no store): VBT with each miss mode on scene seeds
0..N-1 and Success on the same seeds, as `vbt reproduce` collects them. Each observation is
privileged low-dimensional features (the tool relative to the shirt's grasp point, the lift
fraction, the finger opening, the gripper state), four stacked as the image data stacks
frames. Trains IQL with the product's own loop and update (`vbt_core.learn.train`,
augmentation off, the defaults otherwise: expectile 0.9, gamma 0.99, batch 64) on six
datasets: VBT of the far miss alone, of the premature close alone, and of the default mix
(each seed's episode is the run of the mode that seed draws), each alone and with the
Success episodes; as the product's datasets do, only episodes that conform to their protocol
and succeed. Then, on each dataset's own VBT episodes, at the first missed grasp,
recovery open and successful grasp: Q (the target network, as the product serves it), V,
and G, the realised discounted return-to-go (`returns_to_go`), means and standard errors
over episodes; and mean Q - G over every VBT step.

Prints one JSON object. Usage: python bench/critic.py [--episodes 100] [--steps 30000]
[--seeds 1] [--datasets far,premature,mix]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from dataclasses import dataclass

import numpy as np

from vbt_core.data.transitions import returns_to_go, rewards_and_masks, stack_indices
from vbt_core.learn import AugmentConfig, NetConfig, TrainConfig
from vbt_core.learn.analysis import KEY_KINDS, batch_values, mean_se
from vbt_core.learn.model import load_model
from vbt_core.learn.train import train
from vbt_core.protocols.events import MISSED_GRASP
from vbt_core.protocols.runner import EpisodeRunner
from vbt_core.protocols.scripted import DEFAULT_MISS_MIX, MISS_MODES, ScriptedOperator, draw_miss_mode
from vbt_core.sim import ShirtGraspEnv, SimConfig

MIXES = {"far": {"far": 1.0}, "premature": {"premature": 1.0}, "mix": DEFAULT_MISS_MIX}


def features(env: ShirtGraspEnv) -> np.ndarray:
    p = env.privileged()
    return np.r_[p["ee_pos"] - p["grasp_point"], p["lift_fraction"], p["finger_opening"],
                 env.observe()["gripper_closed"]].astype(np.float32)


@dataclass
class Episode:
    states: np.ndarray  # (T + 1, F)
    actions: np.ndarray  # (T, 5)
    terminated: np.ndarray  # (T,)
    success: bool
    conforms: bool
    key_steps: dict[str, int]  # first step of each key event kind


class Features:
    """A sink that keeps the privileged features after each step (it reads the env)."""

    def __init__(self, env: ShirtGraspEnv):
        self.env = env

    def start(self, protocol, seed, sim_config, observation):
        self.states, self.actions, self.terminated = [features(self.env)], [], []

    def record(self, step):
        self.states.append(features(self.env))
        self.actions.append(step.action.to_array())
        self.terminated.append(step.terminated)


def play(runner: EpisodeRunner, protocol: str, seed: int, miss_mix: dict | None = None) -> Episode:
    sink = runner.sink
    result = runner.run(protocol, seed, ScriptedOperator(seed, miss_mix=miss_mix).source(protocol, runner.env))
    firsts = {}
    for event in result.key_events:
        firsts.setdefault(event.kind, event.step)
    return Episode(np.array(sink.states), np.array(sink.actions, np.float32), np.array(sink.terminated),
                   result.success, result.conforms, firsts)


class Transitions:
    """The episodes' transitions, stacked four deep, with the product's rewards and masks."""

    def __init__(self, episodes: list[Episode]):
        obs, nxt, actions, rewards, masks, offset = [], [], [], [], [], 0
        states = np.concatenate([e.states for e in episodes])
        for e in episodes:
            rows = stack_indices(len(e.actions), offset)
            obs.append(rows[:-1]), nxt.append(rows[1:]), actions.append(e.actions)
            r, m = rewards_and_masks(e.terminated, e.success)
            rewards.append(r), masks.append(m)
            offset += len(e.states)
        self.states, self.obs, self.next = states, np.concatenate(obs), np.concatenate(nxt)
        self.actions = np.concatenate(actions)
        self.rewards = np.concatenate(rewards).astype(np.float32)
        self.masks = np.concatenate(masks).astype(np.float32)

    def __len__(self) -> int:
        return len(self.actions)

    def batch(self, i: np.ndarray) -> dict:
        return {"observations": {"state": self.states[self.obs[i]]}, "actions": self.actions[i],
                "rewards": self.rewards[i], "masks": self.masks[i],
                "next_observations": {"state": self.states[self.next[i]]}}

    def sample(self, batch_size: int, rng: np.random.Generator) -> dict:
        return self.batch(rng.integers(0, len(self), batch_size))


def critic_at_key_steps(model, episodes: list[Episode], gamma: float) -> dict:
    """Q, V, G and Q - V at each key event (first of its kind), over `episodes`; Q - G overall."""
    at = {kind: {"q": [], "v": [], "g": [], "q_minus_v": []} for kind in KEY_KINDS}
    errors = []
    for e in episodes:
        data = Transitions([e])
        q, v = batch_values(model, data.batch(np.arange(len(data))))
        g = returns_to_go(data.rewards, data.masks, gamma)
        errors.append(q - g)
        for kind, step in e.key_steps.items():
            if kind in at:
                for name, value in (("q", q[step]), ("v", v[step]), ("g", g[step]), ("q_minus_v", q[step] - v[step])):
                    at[kind][name].append(float(value))
    errors = np.concatenate(errors)
    return {"key_steps": {kind: {name: mean_se(values) for name, values in row.items()} for kind, row in at.items()},
            "mean_q_minus_g": float(errors.mean()), "mean_abs_q_minus_g": float(np.abs(errors).mean())}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=100, help="VBT episodes a dataset (and Success ones beside)")
    parser.add_argument("--steps", type=int, default=30_000)
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--datasets", default=",".join(MIXES))
    args = parser.parse_args()
    env = ShirtGraspEnv(SimConfig(image_height=16, image_width=16))
    runner = EpisodeRunner(env, sink=Features(env))
    start = time.perf_counter()
    seeds = range(args.episodes)
    by_mode = {mode: [play(runner, "vbt", s, {mode: 1.0}) for s in seeds] for mode in MISS_MODES}
    success = [e for e in (play(runner, "success", s) for s in seeds) if e.conforms and e.success]
    env.close()
    report: dict = {"episodes": args.episodes, "steps": args.steps, "collect_s": round(time.perf_counter() - start, 1),
                    "success_episodes": len(success),
                    "conforming": {mode: sum(e.conforms and e.success for e in runs) for mode, runs in by_mode.items()}}
    for name in args.datasets.split(","):
        vbt = [e for e in (by_mode[draw_miss_mode(s, MIXES[name])][s] for s in seeds) if e.conforms and e.success]
        assert all(MISSED_GRASP in e.key_steps for e in vbt), "a conforming VBT episode has missed on purpose"
        for label, episodes in ((f"{name}/vbt", vbt), (f"{name}/vbt+success", vbt + success)):
            runs = []
            for seed in range(args.seeds):
                config = TrainConfig(algo="iql", steps=args.steps, seed=seed, augment=AugmentConfig.off(),
                                     net=NetConfig(), checkpoint_every=args.steps, log_every=1000)
                with tempfile.TemporaryDirectory() as workdir:
                    began = time.perf_counter()
                    train(config, Transitions(episodes), workdir)
                    seconds = time.perf_counter() - began
                    model = load_model(workdir)
                runs.append({"seed": seed, "train_s": round(seconds, 1), "grad_steps_per_s": round(args.steps / seconds, 1),
                             **critic_at_key_steps(model, vbt, config.gamma)})
                assert model.step == args.steps
            report[label] = {"episodes": len(episodes), "transitions": len(Transitions(episodes)), "runs": runs}
            print(json.dumps({label: {r["seed"]: r["key_steps"]["missed_grasp"]["q_minus_v"] for r in runs}}), flush=True)
    print(json.dumps(report))


if __name__ == "__main__":
    main()
