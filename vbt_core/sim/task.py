"""The shirt-grasping task: start an episode (fold, settle) and judge it; the reward it
pays is the contract's (vbt_core.contract.reward)."""

from __future__ import annotations

import numpy as np

from vbt_core.sim import success
from vbt_core.sim.physics import Physics
from vbt_core.sim.scene import SHIRT_RADIUS, Fold, SceneSpec


def fold_offsets(rest: np.ndarray, fold: Fold, spacing: float, layer_gap: float) -> np.ndarray:
    """Vertex displacements (N, 3), in the shirt's frame, that fold one part over the rest.

    The crease runs along a row or column of the mesh grid and the vertices beyond it are
    reflected across it. Reflecting a grid across one of its own lines maps every edge to an
    edge of the same length, so the inextensible cloth takes the fold as it is. The folded
    layer starts `layer_gap` above the other; the cloth does not collide with itself (that
    cost 2.5x the physics time), so while settling it comes to rest on the table beside, and
    through, the layer below: a flat fold the cameras see as a changed outline.
    """
    offsets = np.zeros_like(rest)
    if fold.kind == "none":
        return offsets
    lo, hi = rest.min(axis=0), rest.max(axis=0)
    torso_half = np.abs(rest[np.isclose(rest[:, 0], lo[0])][:, 1]).max()
    depth = fold.rows * spacing
    axis, line, sign = {
        "hem": (0, lo[0] + depth, -1.0),
        "collar": (0, hi[0] - depth, 1.0),
        "left_sleeve": (1, -torso_half + depth - spacing, -1.0),
        "right_sleeve": (1, torso_half - depth + spacing, 1.0),
    }[fold.kind]
    distance = sign * (rest[:, axis] - line)
    beyond = distance > 1e-9
    offsets[beyond, axis] = -2 * sign * distance[beyond]
    offsets[beyond, 2] = layer_gap
    return offsets


def initialize_episode(physics: Physics, spec: SceneSpec, rest: np.ndarray, spacing: float,
                       settle_steps: int) -> None:
    """Fold the shirt as the scene drew it, then let it settle on the table.

    `rest` is the flat mesh in the shirt's own frame (vbt_core.sim.shirt.shirt_mesh).
    """
    offsets = fold_offsets(rest, spec.fold, spacing, layer_gap=2.5 * SHIRT_RADIUS)
    c, s = np.cos(spec.shirt_yaw), np.sin(spec.shirt_yaw)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    physics.data.qpos[physics.shirt_qpos] += (offsets @ rotation.T).ravel()
    physics.forward()
    physics.step(settle_steps)


def evaluate(physics: Physics) -> dict:
    fraction = physics.lift_fraction()
    grasped, touching = physics.gripper_contacts()
    return {"lift_fraction": fraction, "success": success.is_success(fraction),
            "grasped": grasped, "touching": touching}
