"""The shirt-grasping task: start an episode (crumple, settle), observe, reward."""

from __future__ import annotations

import numpy as np

from vbt_core.sim import success
from vbt_core.sim.physics import Physics
from vbt_core.sim.scene import FOLDS, SHIRT_RADIUS, Fold, SceneSpec

STEP_REWARD = -0.01
SUCCESS_REWARD = 1.0


def fold_offsets(rest: np.ndarray, fold: Fold, layer_gap: float) -> np.ndarray:
    """Vertex displacements (N, 3), in the shirt's frame, that fold one part over the rest.

    Folding reflects the vertices beyond a line across it. That keeps every edge on either side
    of the crease at its rest length; the few edges that cross the crease are shortened, and
    the edge constraints restore them while the shirt settles. The folded layer is laid
    `layer_gap` above the other one and self-collision keeps it there.
    """
    offsets = np.zeros_like(rest)
    if fold.kind == "none":
        return offsets
    lo, hi = rest.min(axis=0), rest.max(axis=0)
    torso_half = np.abs(rest[rest[:, 0] < lo[0] + 0.05][:, 1]).max()
    # A line through `point` with unit `normal`; vertices on the normal's side get folded.
    if fold.kind == "hem":
        point, angle = np.array([lo[0] + fold.depth, 0.0]), np.pi
    elif fold.kind == "left_sleeve":
        point, angle = np.array([0.0, -torso_half + fold.depth / 2]), -np.pi / 2
    elif fold.kind == "right_sleeve":
        point, angle = np.array([0.0, torso_half - fold.depth / 2]), np.pi / 2
    elif fold.kind == "corner":
        point, angle = np.array([lo[0], -torso_half]) + 1.5 * fold.depth, -3 * np.pi / 4
    else:
        raise ValueError(f"fold.kind: expected one of {FOLDS}, got {fold.kind!r}")
    angle += fold.tilt
    normal = np.array([np.cos(angle), np.sin(angle)])
    distance = (rest[:, :2] - point) @ normal
    beyond = distance > 0
    offsets[beyond, :2] = -2 * distance[beyond, None] * normal
    offsets[beyond, 2] = layer_gap
    return offsets


def initialize_episode(physics: Physics, spec: SceneSpec, rest: np.ndarray, settle_steps: int) -> None:
    """Fold the shirt as the scene drew it, then let it settle on the table.

    `rest` is the flat mesh in the shirt's own frame (vbt_core.sim.shirt.shirt_mesh).
    """
    offsets = fold_offsets(rest, spec.fold, layer_gap=2.5 * SHIRT_RADIUS)
    c, s = np.cos(spec.shirt_yaw), np.sin(spec.shirt_yaw)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    physics.data.qpos[physics.shirt_qpos] += (offsets @ rotation.T).ravel()
    physics.forward()
    physics.step(settle_steps)


def reward(ended: bool, succeeded: bool) -> float:
    """-0.01 on every transition, +1 on the final transition of a successful episode."""
    return STEP_REWARD + (SUCCESS_REWARD if ended and succeeded else 0.0)


def evaluate(physics: Physics) -> dict:
    fraction = physics.lift_fraction()
    return {"lift_fraction": fraction, "success": success.is_success(fraction),
            "grasped": physics.shirt_grasped()}
