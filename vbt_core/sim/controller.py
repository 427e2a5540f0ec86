"""Cartesian control: a tool-centre-point target to arm joint targets, by differential IK (mink).

IK runs on a robot-only model (the arm and gripper, no cloth), so the QP has 8 variables
however many vertices the shirt has.
"""

from __future__ import annotations

from importlib import resources

import mink
import mujoco
import numpy as np

from vbt_core.sim.physics import ARM_JOINTS


class CartesianController:
    def __init__(self, rotation: np.ndarray | None = None, iterations: int = 20, tolerance: float = 2e-4):
        xml = resources.files("vbt_core.sim").joinpath("assets/robot.xml").read_text()
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.configuration = mink.Configuration(self.model)
        self.configuration.update_from_keyframe("home")
        self._arm = np.array([self.model.joint(j).qposadr[0] for j in ARM_JOINTS])
        self.home = self.configuration.q[self._arm].copy()
        if rotation is None:
            rotation = self.configuration.get_transform_frame_to_world("tcp", "site").rotation().as_matrix()
        self.rotation = mink.SO3.from_matrix(rotation)
        self.task = mink.FrameTask("tcp", "site", position_cost=1.0, orientation_cost=1.0)
        self.posture = mink.PostureTask(self.model, cost=1e-3)
        self.posture.set_target_from_configuration(self.configuration)
        self.limits = [mink.ConfigurationLimit(self.model)]
        self.iterations = iterations
        self.tolerance = tolerance

    def solve(self, q_arm: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Arm joint angles that put the tool centre point at `target` with the fixed orientation."""
        q = self.configuration.q.copy()
        q[self._arm] = q_arm
        self.configuration.update(q)
        self.task.set_target(mink.SE3.from_rotation_and_translation(self.rotation, np.asarray(target)))
        dt = 0.5
        for _ in range(self.iterations):
            velocity = mink.solve_ik(self.configuration, [self.task, self.posture], dt, "daqp",
                                     damping=1e-4, limits=self.limits)
            self.configuration.integrate_inplace(velocity, dt)
            error = self.task.compute_error(self.configuration)
            if np.linalg.norm(error[:3]) < self.tolerance and np.linalg.norm(error[3:]) < 1e-3:
                break
        return self.configuration.q[self._arm].copy()
