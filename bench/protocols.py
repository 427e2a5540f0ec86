"""Scripted operators over many seeds: conformance and success rate per protocol, per VBT miss
mode, and how close each mode's miss is to a state the data also leaves with a better action.

Prints one JSON object. For each protocol: the share of episodes that conform, that end in
success (simulator ground truth), and the mean episode length. VBT runs every seed once per
miss mode (`vbt.modes`); `vbt` itself is the default mix, whose episode of seed s is exactly
the run of the mode that seed draws (the mode has a random stream of its own).

The aliasing figure (`vbt.aliasing`): a miss state is the observation in which the closing
action was taken. For each one, the distance to the nearest success-approach state (an
observation taken with the gripper open on the way to a successful grasp) in the same scene,
in proprioception (tool position, cm; the gripper is open in both) and in pixels (mean
absolute difference over both cameras, 0-255, at the bench's 32x32), beside one typical step
(the median distance between consecutive approach states). Two sets of approach states: the
Success episode of the same scene (`to_success_episode`), and the VBT episode's own
re-approach after its recovery (`to_own_recovery`).
Usage: python bench/protocols.py [--seeds N] [--protocols vbt,success,coverage,play]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from vbt_core.contract import CAMERAS
from vbt_core.protocols import COLLECTION_PROTOCOLS
from vbt_core.protocols.events import MISSED_GRASP, RECOVERY_OPEN, SUCCESSFUL_GRASP
from vbt_core.protocols.runner import EpisodeRunner
from vbt_core.protocols.scripted import MISS_MODES, ScriptedOperator, draw_miss_mode
from vbt_core.sim import ShirtGraspEnv, SimConfig


class Observations:
    """A sink that keeps each observation: [i] is the one action i was taken in."""

    def start(self, protocol, seed, sim_config, observation):
        self.seen = [observation]

    def record(self, step):
        self.seen.append(step.observation)


def play(runner: EpisodeRunner, protocol: str, seed: int, miss_mix: dict | None = None):
    sink = runner.sink = Observations()
    result = runner.run(protocol, seed, ScriptedOperator(seed, miss_mix=miss_mix).source(protocol, runner.env))
    return result, sink.seen


def rates(results) -> dict:
    return {"conformance_rate": float(np.mean([r.conforms for r in results])),
            "success_rate": float(np.mean([r.success for r in results])),
            "mean_steps": float(np.mean([r.num_steps for r in results]))}


def first(result, kind: str) -> int | None:
    return next((e.step for e in result.key_events if e.kind == kind), None)


def distances(state: dict, others: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """(tool distance in cm, mean absolute pixel difference) from `state` to each of `others`."""
    ee = np.array([o["ee_pos"] for o in others])
    tool = np.linalg.norm(ee - np.asarray(state["ee_pos"]), axis=1) * 100
    pixels = np.mean([np.abs(np.array([o[c] for o in others], dtype=np.float32) - np.asarray(state[c], np.float32))
                      .mean(axis=(1, 2, 3)) for c in CAMERAS], axis=0)
    return tool, pixels


def approach(result, seen) -> list[dict]:
    """The gripper-open observations on the way to the first successful grasp."""
    end = first(result, SUCCESSFUL_GRASP)
    start = first(result, RECOVERY_OPEN)
    start = 0 if start is None else start + 1
    return [] if end is None else [seen[i] for i in range(start, end) if not seen[i]["gripper_closed"]]


def typical_step(success_runs) -> dict:
    """The median distance between consecutive approach states of the Success episodes."""
    steps = []
    for result, seen in success_runs.values():
        states = approach(result, seen)
        steps += [np.concatenate(distances(a, [b])) for a, b in zip(states, states[1:])]
    tool, pixels = np.median(steps, axis=0)
    return {"tool_cm": float(tool), "pixels": float(pixels)}


def aliasing(vbt_runs, success_runs) -> dict:
    """The figure the docstring describes, per miss mode."""
    typical = typical_step(success_runs)
    figure = {"typical_step": typical}
    for mode, runs in vbt_runs.items():
        near = {"to_success_episode": [], "to_own_recovery": []}
        for seed, (result, seen) in runs.items():
            miss = first(result, MISSED_GRASP)
            targets = {"to_success_episode": approach(*success_runs[seed]), "to_own_recovery": approach(result, seen)}
            for name, states in targets.items():
                if miss is not None and states:
                    tool, pixels = distances(seen[miss], states)
                    near[name].append((tool.min(), pixels.min()))
        figure[mode] = {name: {"episodes": len(pairs),
                               "median_tool_cm": float(np.median([p[0] for p in pairs])),
                               "median_pixels": float(np.median([p[1] for p in pairs])),
                               "within_one_step": float(np.mean([p[0] <= typical["tool_cm"] and p[1] <= typical["pixels"]
                                                                 for p in pairs]))}
                        for name, pairs in near.items()}
    return figure


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument("--protocols", default=",".join(COLLECTION_PROTOCOLS))
    args = parser.parse_args()
    protocols = args.protocols.split(",")
    env = ShirtGraspEnv(SimConfig(image_height=32, image_width=32))
    runner = EpisodeRunner(env)
    seeds = range(args.seeds)
    report: dict = {"seeds": args.seeds}
    kept: dict = {}
    for protocol in ["success", *(p for p in protocols if p != "success")] if "vbt" in protocols else protocols:
        start = time.perf_counter()
        if protocol == "vbt":
            runs = {mode: {seed: play(runner, "vbt", seed, {mode: 1.0}) for seed in seeds} for mode in MISS_MODES}
            drawn = [runs[draw_miss_mode(seed)][seed][0] for seed in seeds]
            report["vbt"] = {**rates(drawn), "modes": {mode: rates([r for r, _ in runs[mode].values()]) for mode in MISS_MODES}}
            report["vbt"]["aliasing"] = aliasing(runs, kept["success"])
            assert all(len(runs[mode]) == args.seeds for mode in MISS_MODES)
        else:
            runs = {seed: play(runner, protocol, seed) for seed in seeds}
            report[protocol] = rates([r for r, _ in runs.values()])
            if protocol == "success":
                kept["success"] = runs
        report[protocol]["seconds"] = round(time.perf_counter() - start, 1)
    env.close()
    print(json.dumps({k: report[k] for k in ["seeds", *protocols]}))


if __name__ == "__main__":
    main()
