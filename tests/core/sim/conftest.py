import numpy as np
import pytest

from vbt_core.sim import ShirtGraspEnv, SimConfig


@pytest.fixture(scope="module")
def env():
    env = ShirtGraspEnv(SimConfig())
    yield env
    env.close()


def act(dx=0.0, dy=0.0, dz=0.0, gripper=0, terminate=0):
    return {"dx": dx, "dy": dy, "dz": dz, "gripper": gripper, "terminate": terminate}


def drive_to(env, goal, gripper, max_steps=20):
    """Step the tool target straight to `goal` in clipped steps; returns the last info."""
    info = {}
    for _ in range(max_steps):
        delta = np.clip(np.asarray(goal) - env.target, -0.05, 0.05)
        _, _, _, _, info = env.step(act(*delta, gripper=gripper))
        if np.abs(delta).max() < 1e-6:
            break
    return info


def pinch_and_lift(env, point):
    """Open above `point`, descend to the table, close, lift 35 cm: the last info."""
    point = np.array([point[0], point[1], 0.0])
    drive_to(env, point + [0, 0, 0.06], 0)
    drive_to(env, point, 0)
    drive_to(env, point, 1, max_steps=2)
    return drive_to(env, point + [0, 0, 0.35], 1)
