"""Where the collected data is thin: where, in the shirt's own frame, the grasps landed (missed
and successful), which folds and how many distractors the scenes have had, and the success
rate of each; and a random scene of the kind least seen, for the cockpit's "Random thin scene".

A scene is named by its seed (vbt_core.sim.scene.draw_scene), so the fold, the distractors and
the shirt's pose of every stored episode are drawn again from it here, never stored twice."""

from __future__ import annotations

import math
import random
from collections import Counter, defaultdict

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.db.models import Episode, Frame, KeyEvent
from vbt_core.protocols.events import MISSED_GRASP, SUCCESSFUL_GRASP
from vbt_core.sim import SimConfig
from vbt_core.sim.scene import FOLDS, SceneSpec, draw_scene
from vbt_core.sim.shirt import shirt_mesh

GRASPS = (MISSED_GRASP, SUCCESSFUL_GRASP)


def scene_kind(seed: int, config: SimConfig) -> tuple[str, int]:
    """What a scene is, as coverage counts it: the shirt's fold and the number of distractors."""
    spec = draw_scene(seed, config)
    return spec.fold.kind, len(spec.distractors)


def to_shirt_frame(spec: SceneSpec, x: float, y: float) -> tuple[float, float]:
    """A table point (x, y) in the frame of the scene's shirt: its centre, turned by its yaw."""
    dx, dy = x - spec.shirt_pos[0], y - spec.shirt_pos[1]
    c, s = math.cos(spec.shirt_yaw), math.sin(spec.shirt_yaw)
    return c * dx + s * dy, -s * dx + c * dy


def _rates(counts: Counter, successes: Counter) -> list[dict]:
    return [{"kind": kind, "episodes": n, "successes": successes[kind], "success_rate": successes[kind] / n}
            for kind, n in sorted(counts.items(), key=lambda item: str(item[0]))]


def coverage(session: Session, protocols: list[str] | None = None, config: SimConfig | None = None) -> dict:
    """The complete episodes (out of the trash; of `protocols` if given) by scene kind, and
    their grasps in the shirt's frame: x along the shirt (hem to collar), y across it, metres."""
    query = select(Episode).where(Episode.status == "complete", Episode.trashed_at.is_(None))
    if protocols:
        query = query.where(Episode.protocol.in_(protocols))
    episodes = {e.id: e for e in session.scalars(query)}
    specs = {i: draw_scene(e.seed, SimConfig.from_dict(e.sim_config)) for i, e in episodes.items()}
    folds, distractors, fold_wins, distractor_wins, kinds = Counter(), Counter(), Counter(), Counter(), Counter()
    for i, spec in specs.items():
        folds[spec.fold.kind] += 1
        distractors[len(spec.distractors)] += 1
        kinds[(spec.fold.kind, len(spec.distractors))] += 1
        fold_wins[spec.fold.kind] += bool(episodes[i].success)
        distractor_wins[len(spec.distractors)] += bool(episodes[i].success)
    grasps: dict[str, list[dict]] = defaultdict(list)
    rows = session.execute(select(KeyEvent.episode_id, KeyEvent.kind, Frame.ee_x, Frame.ee_y)
                           .join(Frame, (Frame.episode_id == KeyEvent.episode_id) & (Frame.index == KeyEvent.step + 1))
                           .where(KeyEvent.kind.in_(GRASPS), KeyEvent.episode_id.in_(list(episodes))))
    for episode_id, kind, x, y in rows:
        u, v = to_shirt_frame(specs[episode_id], x, y)
        grasps[kind].append({"episode_id": episode_id, "x": u, "y": v})
    config = config or SimConfig()  # whose distractor range names the kinds there are
    outline = shirt_mesh(config.shirt)[0][:, :2]
    every_kind = [(f, n) for f in FOLDS for n in range(config.max_distractors + 1)]
    fewest = min((kinds[k] for k in every_kind), default=0)
    return {"episodes": len(episodes), "grasps": {k: grasps[k] for k in GRASPS},
            "shirt_outline": np.round(outline, 4).tolist(),
            "folds": _rates(folds, fold_wins), "distractors": _rates(distractors, distractor_wins),
            "thinnest": [{"fold": f, "distractors": n, "episodes": kinds[(f, n)]} for f, n in every_kind
                         if kinds[(f, n)] == fewest]}


def thin_seed(session: Session, config: SimConfig, tries: int = 2000) -> int:
    """A random scene seed whose kind (fold, distractor count) is among the least collected."""
    thinnest = {(t["fold"], t["distractors"]) for t in coverage(session, config=config)["thinnest"]}
    rng = random.Random()
    for _ in range(tries):
        seed = rng.randrange(2**31)
        if scene_kind(seed, config) in thinnest:
            return seed
    return rng.randrange(2**31)
