"""Simulator speed: full control steps per second (physics + both cameras), one core.

Prints one JSON object. Drives a scripted grasp-and-lift so contact-heavy steps are included.
Usage: python bench/sim.py [--episodes N]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from vbt_core.sim import ShirtGraspEnv, SimConfig


def grasp_actions(env: ShirtGraspEnv) -> list[dict]:
    """Approach the shirt's centre, descend, close, lift: 30 steps with contacts."""
    centre = env.privileged()["shirt_vertices"].mean(axis=0)
    start = env.target
    plan, gripper = [], 0
    waypoints = [(centre + [0, 0, 0.1], 0), (centre + [0, 0, -0.1], 0), (None, 1), (None, 1),
                 (centre + [0, 0, 0.4], 1)]
    position = start.copy()
    for goal, gripper in waypoints:
        if goal is None:
            plan.append(np.zeros(3))
            continue
        while np.linalg.norm(goal - position) > 1e-6 and len(plan) < 60:
            step = np.clip(goal - position, -0.05, 0.05)
            position = np.clip(position + step, env.config.workspace_low, env.config.workspace_high)
            plan.append(step)
            if np.allclose(step, 0):
                break
    grips = [0] * len(plan)
    for i in range(len(plan)):
        grips[i] = 1 if i >= len(plan) - 9 else 0
    return [dict(dx=d[0], dy=d[1], dz=d[2], gripper=g, terminate=0) for d, g in zip(plan, grips)]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=3)
    args = parser.parse_args()
    config = SimConfig()
    env = ShirtGraspEnv(config)
    physics_s = render_s = 0.0
    steps = 0
    reset_s = []
    for seed in range(args.episodes):
        t0 = time.perf_counter()
        env.reset(seed=seed)
        reset_s.append(time.perf_counter() - t0)
        for action in grasp_actions(env):
            t0 = time.perf_counter()
            # step() = physics + one render; a second render measures rendering alone.
            obs, *_ = env.step(action)
            t1 = time.perf_counter()
            env.render_views()
            t2 = time.perf_counter()
            render_s += t2 - t1
            physics_s += (t1 - t0) - (t2 - t1)
            steps += 1
    env.close()
    total = physics_s + render_s
    print(json.dumps({
        "control_hz": round(steps / total, 2),
        "physics_ms": round(1000 * physics_s / steps, 2),
        "render_ms": round(1000 * render_s / steps, 2),
        "reset_ms": round(1000 * float(np.mean(reset_s)), 1),
        "steps": steps,
        "image": [config.image_height, config.image_width],
        "substeps": config.substeps,
        "timestep": config.timestep,
        "mujoco_gl": os.environ["MUJOCO_GL"],
    }))


if __name__ == "__main__":
    main()
