"""The shirt mesh, its folds and the success rule."""

import colorsys

import numpy as np
import pytest

from vbt_core.sim import ShirtGraspEnv, SimConfig, success
from vbt_core.sim.scene import FOLDS, Fold, draw_scene
from vbt_core.sim.shirt import ShirtShape, shirt_mesh
from vbt_core.sim.task import fold_offsets


def edge_lengths(vertices, triangles):
    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    return np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1)


def test_shirt_is_t_shaped():
    vertices, triangles = shirt_mesh(ShirtShape())
    width_at_hem = np.ptp(vertices[vertices[:, 0] < vertices[:, 0].min() + 1e-9][:, 1])
    width_at_sleeves = np.ptp(vertices[:, 1])
    assert width_at_sleeves > width_at_hem + 0.1, "sleeves should stick out past the torso"
    assert triangles.max() < len(vertices) and len(np.unique(triangles)) == len(vertices)


@pytest.mark.parametrize("kind", FOLDS)
@pytest.mark.parametrize("rows", [1, 3])
def test_folds_keep_every_edge_length(kind, rows):
    shape = ShirtShape()
    vertices, triangles = shirt_mesh(shape)
    folded = vertices + fold_offsets(vertices, Fold(kind, rows), shape.spacing, layer_gap=0.0)
    moved = np.abs(folded - vertices).max(axis=1) > 1e-9
    assert moved.any() == (kind != "none")
    assert moved.sum() < len(vertices) / 2, "a fold turns over the smaller part"
    np.testing.assert_allclose(edge_lengths(folded, triangles), edge_lengths(vertices, triangles), atol=1e-9)


def test_scenes_start_with_nothing_lifted():
    env = ShirtGraspEnv(SimConfig(image_height=16, image_width=16))
    for seed in range(12):
        env.reset(seed=seed)
        vertices = env.privileged()["shirt_vertices"]
        assert vertices[:, 2].max() < success.LIFT_CLEARANCE / 2, f"seed {seed}: {env.scene.fold}"
    env.close()


def test_lift_fraction_counts_vertices_above_the_clearance():
    vertices = np.zeros((10, 3))
    vertices[:8, 2] = success.LIFT_CLEARANCE + 0.001
    assert success.lift_fraction(vertices, table_z=0.0) == pytest.approx(0.8)
    assert not success.is_success(0.8), "more than 80% is needed"
    vertices[8, 2] = 1.0
    assert success.is_success(success.lift_fraction(vertices, table_z=0.0))


def test_scenes_hold_0_to_4_distractors_of_any_colour_but_blue():
    config = SimConfig(image_height=16, image_width=16)
    counts = []
    for seed in range(60):
        scene = draw_scene(seed, config)
        counts.append(len(scene.distractors))
        for d in scene.distractors:
            hue = colorsys.rgb_to_hsv(*d.rgba[:3])[0] * 360
            saturation = colorsys.rgb_to_hsv(*d.rgba[:3])[1]
            assert not (190 <= hue <= 260 and saturation > 0.2), f"seed {seed}: a blue distractor {d.rgba}"
    assert min(counts) == 0 and max(counts) == config.max_distractors == 4
    assert set(counts) == {0, 1, 2, 3, 4}
    env = ShirtGraspEnv(config)
    env.reset(seed=int(np.argmax(counts)))
    assert len(env.privileged()["distractors"]) == 4, "every drawn distractor is in the physics"
    env.close()
