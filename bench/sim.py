"""Simulator speed: full control steps per second (physics + both cameras), one core.

Prints one JSON object. Each episode is the scripted Success operator's grasp and lift, so
contact-heavy steps (fingers on the cloth, the cloth lifted off the table) are what is timed;
the bench fails unless every episode lifts the shirt to success.
Usage: python bench/sim.py [--episodes N]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from vbt_core.protocols.scripted import ScriptedOperator
from vbt_core.sim import ShirtGraspEnv, SimConfig


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=3)
    args = parser.parse_args()
    config = SimConfig()
    env = ShirtGraspEnv(config)
    physics_s = render_s = 0.0
    steps, grasped_steps = 0, 0
    reset_s, lift = [], []
    for seed in range(args.episodes):
        t0 = time.perf_counter()
        env.reset(seed=seed)
        reset_s.append(time.perf_counter() - t0)
        info = {}
        for action in ScriptedOperator(seed).actions("success", env):
            t0 = time.perf_counter()
            # step() = physics + one render; a second render measures rendering alone.
            _, _, terminated, truncated, info = env.step(action)
            t1 = time.perf_counter()
            env.render_views()
            t2 = time.perf_counter()
            render_s += t2 - t1
            physics_s += (t1 - t0) - (t2 - t1)
            steps += 1
            grasped_steps += bool(info["grasped"])
            if terminated or truncated:
                break
        lift.append(round(float(info["lift_fraction"]), 3))
        assert info["success"], f"seed {seed}: the grasp lifted only {lift[-1]:.0%} of the shirt"
    env.close()
    total = physics_s + render_s
    print(json.dumps({
        "control_hz": round(steps / total, 2),
        "physics_ms": round(1000 * physics_s / steps, 2),
        "render_ms": round(1000 * render_s / steps, 2),
        "reset_ms": round(1000 * float(np.mean(reset_s)), 1),
        "steps": steps,
        "grasped_steps": grasped_steps,
        "final_lift_fraction": lift,
        "image": [config.image_height, config.image_width],
        "substeps": config.substeps,
        "timestep": config.timestep,
        "mujoco_gl": os.environ["MUJOCO_GL"],
    }))


if __name__ == "__main__":
    main()
