"""robosuite's Lift, the anchor of `vbt bench sim`'s side-by-side: run by robosuite's own python
(a side environment, since robosuite pins its own MuJoCo; docs/testing.md), driven over
stdin by bench/sim.py. A UR5e, a rigid cube, two 96x96 cameras, 10 Hz control, each step a
random move of 2 cm under robosuite's default controller (OSC on the arm); and the same Lift
without cameras, to set physics and control apart from rendering.

Reads one line per request, `steps N`, and answers one JSON line: the seconds N env.step calls
took with the cameras (physics and both images, as our env's step) and without, and the steps
taken; `quit` ends it. Each env is reset every 100 steps (outside the timed calls), as our
episodes are."""

from __future__ import annotations

import json
import os
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import robosuite  # noqa: E402

MOVE_M = 0.02
EPISODE_STEPS = 100
WARM_UP_STEPS = 20


class RandomMoves:
    """One Lift env stepped by random 2 cm moves, its step calls timed."""

    def __init__(self, cameras: bool, seed: int):
        self.env = robosuite.make("Lift", robots="UR5e", has_renderer=False, has_offscreen_renderer=cameras,
                                  use_camera_obs=cameras, camera_names=["agentview", "robot0_eye_in_hand"],
                                  camera_heights=96, camera_widths=96, control_freq=10,
                                  horizon=10 * EPISODE_STEPS)
        arm = self.env.robots[0].part_controllers["right"]
        self.metres_per_unit = float(np.asarray(arm.output_max)[0]) / float(np.asarray(arm.input_max)[0])
        self.rng = np.random.default_rng(seed)
        self.env.reset()
        for _ in range(WARM_UP_STEPS):  # numba compiles robosuite's controller code at its first steps
            self.env.step(np.zeros(self.env.action_dim))
        self.env.reset()
        self.taken = 0

    def run(self, n: int) -> float:
        seconds = 0.0
        for _ in range(n):
            if self.taken and self.taken % EPISODE_STEPS == 0:
                self.env.reset()
            action = np.zeros(self.env.action_dim)
            direction = self.rng.normal(size=3)
            action[:3] = MOVE_M / self.metres_per_unit * direction / np.linalg.norm(direction)
            action[-1] = self.rng.choice([-1.0, 1.0])  # the gripper
            start = time.perf_counter()
            self.env.step(action)
            seconds += time.perf_counter() - start
            self.taken += 1
        return seconds


def main() -> None:
    with_cameras, without = RandomMoves(cameras=True, seed=0), RandomMoves(cameras=False, seed=0)
    print(json.dumps({"ready": True, "robosuite": robosuite.__version__,
                      "offscreen": [int(with_cameras.env.sim.model.vis.global_.offwidth),
                                    int(with_cameras.env.sim.model.vis.global_.offheight),
                                    int(with_cameras.env.sim.model.vis.quality.offsamples)]}), flush=True)
    for line in sys.stdin:
        if line.strip() == "quit":
            break
        n = int(line.split()[1])
        print(json.dumps({"seconds": with_cameras.run(n), "seconds_no_cameras": without.run(n), "steps": n}),
              flush=True)


if __name__ == "__main__":
    main()
