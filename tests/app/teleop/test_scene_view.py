"""The cockpit's 3D view opens framed on the work: from the initial camera pose, the arm's
tool at its start, the shirt's centre and the workspace's corners on the table all fall well
inside a 60-degree view (viser's default field of view), the tool near its middle."""

from __future__ import annotations

import numpy as np

from app.teleop.scene_view import CAMERA_LOOK_AT, CAMERA_POSITION
from vbt_core.sim import SimConfig

HALF_FOV = np.radians(30)


def angle_off_axis(point) -> float:
    eye, axis = np.asarray(CAMERA_POSITION), np.asarray(CAMERA_LOOK_AT) - np.asarray(CAMERA_POSITION)
    ray = np.asarray(point) - eye
    return float(np.arccos(ray @ axis / np.linalg.norm(ray) / np.linalg.norm(axis)))


def test_the_initial_view_is_framed_on_the_arm_and_the_table():
    config = SimConfig()
    assert angle_off_axis(config.start_pos) < np.radians(12), "the tool near the middle of the view"
    assert angle_off_axis((0.5, 0.0, 0.0)) < np.radians(10), "the shirt's centre (drawn 0.45-0.55, -0.06-0.06)"
    (x0, y0, _), (x1, y1, _) = config.workspace_low, config.workspace_high
    for corner in ((x0, y0, 0), (x0, y1, 0), (x1, y0, 0), (x1, y1, 0)):
        assert angle_off_axis(corner) < HALF_FOV, f"workspace corner {corner} in view"
    assert angle_off_axis((0.0, 0.0, 0.3)) < HALF_FOV, "the robot's base and shoulder in view"
