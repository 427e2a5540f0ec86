"""Coverage over real scripted episodes: grasps land where they did in the shirt's own frame
(successful ones on the shirt), scenes are counted by fold and distractors, and the thin-scene
seed draws a kind seen least."""

from __future__ import annotations

import numpy as np

from app.db.migrate import open_store
from app.services.collection import collect_scripted
from app.services.coverage import coverage, scene_kind, thin_seed, to_shirt_frame
from tests.conftest import new_database
from vbt_core.sim import ShirtGraspEnv, SimConfig
from vbt_core.sim.scene import draw_scene

CONFIG = SimConfig(image_height=32, image_width=32)


def test_grasps_in_the_shirts_frame_and_the_thinnest_scenes(tmp_path):
    sessions = open_store(new_database(tmp_path))
    env = ShirtGraspEnv(CONFIG)
    results = [r for _, r in collect_scripted(sessions, env, "vbt", range(3))]
    env.close()
    with sessions() as session:
        found = coverage(session)
        seed = thin_seed(session, CONFIG)
    assert found["episodes"] == 3
    missed = sum(k.kind == "missed_grasp" for r in results for k in r.key_events)
    assert len(found["grasps"]["missed_grasp"]) == missed > 0
    assert len(found["grasps"]["successful_grasp"]) == sum(r.success for r in results) > 0
    outline = np.asarray(found["shirt_outline"])
    for point in found["grasps"]["successful_grasp"]:  # a lifting grasp holds cloth: it is on the shirt
        assert np.min(np.linalg.norm(outline - [point["x"], point["y"]], axis=1)) < 0.03, point
    assert sum(r["episodes"] for r in found["folds"]) == sum(r["episodes"] for r in found["distractors"]) == 3
    seen = {scene_kind(s, CONFIG) for s in range(3)}
    thinnest = {(t["fold"], t["distractors"]) for t in found["thinnest"]}
    assert thinnest and not thinnest & seen, "with most kinds unseen, the thinnest are the unseen ones"
    assert scene_kind(seed, CONFIG) in thinnest


def test_a_point_along_the_turned_shirt_is_on_its_own_x_axis():
    spec = draw_scene(7, CONFIG)
    yaw, (cx, cy) = spec.shirt_yaw, spec.shirt_pos
    assert abs(yaw) > 0.05, "a turned shirt, or the test proves nothing"
    u, v = to_shirt_frame(spec, cx + 0.1 * np.cos(yaw), cy + 0.1 * np.sin(yaw))
    assert abs(u - 0.1) < 1e-9 and abs(v) < 1e-9
