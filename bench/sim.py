"""Simulator speed: full control steps per second (physics + both cameras), one core.

Prints one JSON object. Each episode is the scripted Success operator's grasp and lift, so
contact-heavy steps (fingers on the cloth, the cloth lifted off the table) are what is timed;
the bench fails unless every episode lifts the shirt to success.

With `--robosuite PYTHON` (or VBT_BENCH_ROBOSUITE_PYTHON), a python that has robosuite 1.5
(docs/testing.md): robosuite's Lift (bench/_robosuite_lift.py) steps in a process of its
own, interleaved with ours, as many steps after each of our episodes as that episode took, so
both see the same machine; `robosuite` holds its rate and `vs_robosuite` ours over it, with the
cameras and without (ours: everything but the render; theirs: a Lift made without cameras).
Usage: python bench/sim.py [--episodes N] [--robosuite PYTHON]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np

from vbt_core.protocols.scripted import ScriptedOperator
from vbt_core.sim import ShirtGraspEnv, SimConfig


class RobosuiteLift:
    """bench/_robosuite_lift.py in robosuite's own python: steps on request, timing each."""

    def __init__(self, python: str):
        script = Path(__file__).with_name("_robosuite_lift.py")
        self._process = subprocess.Popen([python, str(script)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                         stderr=subprocess.DEVNULL, text=True)
        ready = self._answer()
        self.version, self.offscreen = ready["robosuite"], ready["offscreen"]
        self.steps, self.seconds, self.seconds_no_cameras = 0, 0.0, 0.0

    def _answer(self) -> dict:
        line = self._process.stdout.readline()
        if not line:
            raise RuntimeError("robosuite's Lift ended early: does that python have robosuite 1.5?")
        return json.loads(line)

    def step(self, n: int) -> None:
        self._process.stdin.write(f"steps {n}\n")
        self._process.stdin.flush()
        answer = self._answer()
        self.steps += answer["steps"]
        self.seconds += answer["seconds"]
        self.seconds_no_cameras += answer["seconds_no_cameras"]

    def close(self) -> None:
        self._process.stdin.write("quit\n")
        self._process.stdin.close()
        self._process.wait(timeout=60)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--robosuite", default=os.environ.get("VBT_BENCH_ROBOSUITE_PYTHON"),
                        help="a python with robosuite 1.5, to step its Lift beside ours")
    args = parser.parse_args()
    anchor = RobosuiteLift(args.robosuite) if args.robosuite else None
    config = SimConfig()
    env = ShirtGraspEnv(config)
    physics_s = render_s = 0.0
    steps, grasped_steps = 0, 0
    reset_s, lifted = [], []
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
        lifted.append(round(float(info["lift_fraction"]), 3))
        assert info["success"], f"seed {seed}: the grasp lifted only {lifted[-1]:.0%} of the shirt"
        if anchor is not None:
            anchor.step(steps - anchor.steps)
    env.close()
    total = physics_s + render_s
    side = {}
    if anchor is not None:
        anchor.close()
        assert anchor.steps == steps
        theirs, theirs_bare = anchor.steps / anchor.seconds, anchor.steps / anchor.seconds_no_cameras
        side = {"robosuite": {"version": anchor.version, "control_hz": round(theirs, 2),
                              "control_hz_no_cameras": round(theirs_bare, 2),
                              "offscreen_width_height_samples": anchor.offscreen},
                "vs_robosuite": round(steps / total / theirs, 3),
                "vs_robosuite_no_cameras": round(steps / physics_s / theirs_bare, 3)}
    print(json.dumps({
        "control_hz": round(steps / total, 2),
        "physics_ms": round(1000 * physics_s / steps, 2),
        "render_ms": round(1000 * render_s / steps, 2),
        "reset_ms": round(1000 * float(np.mean(reset_s)), 1),
        "steps": steps,
        "grasped_steps": grasped_steps,
        "final_lift_fraction": lifted,
        "image": [config.image_height, config.image_width],
        "substeps": config.substeps,
        "timestep": config.timestep,
        "mujoco_gl": os.environ["MUJOCO_GL"],
        **side,
    }))


if __name__ == "__main__":
    main()
