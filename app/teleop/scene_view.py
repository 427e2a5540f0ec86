"""The 3D view of one operator's scene: rigid geometry through mjviser, the cloth as its own
mesh (mjviser draws geoms, not flexes), and the draggable target gizmo."""

from __future__ import annotations

from typing import Callable

import mujoco
import numpy as np
import viser
from mjviser import ViserMujocoScene

from vbt_core.sim import ShirtGraspEnv
from vbt_core.sim.shirt import shirt_mesh

SHIRT_COLOR = (31, 77, 191)
CAMERA_POSITION = (1.25, -0.45, 0.75)  # in front of the table, a little to the side
CAMERA_LOOK_AT = (0.45, 0.0, 0.05)


class SceneView:
    def __init__(self, client: viser.ClientHandle, on_goal: Callable[[np.ndarray], None]):
        """`on_goal(position)` runs when the operator lets go of the dragged target gizmo."""
        self.client = client
        self._on_goal = on_goal
        self._model: mujoco.MjModel | None = None
        self._rigid: ViserMujocoScene | None = None
        self._cloth = None
        self.gizmo = None

    def show(self, env: ShirtGraspEnv) -> None:
        """Draw `env`'s current state; rebuild the handles when its scene (model) changed."""
        model, data = env.physics.model, env.physics.data
        if model is not self._model:
            self.client.scene.reset()
            self._rigid = ViserMujocoScene(self.client, model, num_envs=1)
            self._rigid.camera_tracking_enabled = False
            faces = shirt_mesh(env.config.shirt)[1].astype(np.uint32)
            self._cloth = self.client.scene.add_mesh_simple(
                "/shirt", vertices=env.physics.shirt_vertices().astype(np.float32), faces=faces,
                color=SHIRT_COLOR, side="double", cast_shadow=False)
            self.gizmo = self.client.scene.add_transform_controls(
                "/target", scale=0.12, position=env.target, disable_rotations=True)
            self.gizmo.on_update(self._released)
            self._model = model
            self.client.camera.position = CAMERA_POSITION
            self.client.camera.look_at = CAMERA_LOOK_AT
        self._rigid.update_from_mjdata(data)
        self._cloth.vertices = env.physics.shirt_vertices().astype(np.float32)

    def _released(self, event) -> None:
        if event.phase == "end":
            # A copy: viser updates the handle's position array in place when place_gizmo
            # follows the arm, which turned the goal into the arm's own position mid-walk.
            self._on_goal(np.array(event.target.position, dtype=float))

    def place_gizmo(self, position: np.ndarray) -> None:
        if self.gizmo is not None:
            self.gizmo.position = tuple(float(x) for x in position)
