"""Branching from a stored step: what the critic says about other actions there, and what
actually happens when the policy plays on from there.

Every step stores the physics state after it, so step t of any stored episode can be stood
at again (`ShirtGraspEnv.restore`). From there:

- `q_grid`: Q(s_t, a) over a grid of actions (dx by dy at the step's dz, gripper open and
  closed), the stored action's own dx and dy among the grid's, so its cell is the Q the value
  views serve at that step;
- `monte_carlo`: take the stored action (or a chosen one), then let the checkpoint's policy
  play on, sampling, `rollouts` times; the mean discounted return is a Monte Carlo estimate of
  Q(s_t, a) to set beside the critic's. Rollout r draws its actions from the key of seed
  `seed + r`, and the simulator is deterministic, so a seed gives the same returns.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Mapping

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.db.models import Checkpoint, Episode, Step
from app.services.analysis import model_of, transitions_of
from vbt_core.contract import ACTION_FIELDS, MAX_DELTA, parse_action
from vbt_core.data import FRAME_STACK
from vbt_core.data.codec import decode_physics
from vbt_core.data.transitions import returns_to_go
from vbt_core.learn.policy import PolicyActor
from vbt_core.sim import ShirtGraspEnv, SimConfig

GRID = 11  # cells a side: 1 cm apart over +-5 cm


def _episode(session: Session, episode_id: int, step: int) -> Episode:
    episode = session.get(Episode, episode_id)
    if episode is None or episode.status != "complete":
        raise LookupError(f"episode {episode_id}: no such complete episode")
    if not 0 <= step < episode.num_steps:
        raise ValueError(f"step: expected 0..{episode.num_steps - 1} (a step of episode {episode_id}), got {step}")
    return episode


def stored_actions(session: Session, episode_id: int) -> list[dict[str, float]]:
    rows = session.execute(select(Step.dx, Step.dy, Step.dz, Step.gripper, Step.terminate)
                           .where(Step.episode_id == episode_id).order_by(Step.index)).all()
    return [dict(zip(ACTION_FIELDS, row)) for row in rows]


def restored_env(session: Session, episode_id: int, step: int) -> tuple[ShirtGraspEnv, Callable[[], dict]]:
    """A simulator of the episode's own config and a function that stands it at observation
    `step` (before action `step`), returning that observation; close the env when done."""
    episode = _episode(session, episode_id, step)
    physics = None
    if step:
        blob = session.scalar(select(Step.physics).where(Step.episode_id == episode_id, Step.index == step - 1))
        physics = decode_physics(blob)
    before = stored_actions(session, episode_id)[:step]
    env = ShirtGraspEnv(SimConfig.from_dict(episode.sim_config))
    return env, lambda: env.restore(episode.seed, before, physics)


def q_grid(session: Session, checkpoint: Checkpoint, episode_id: int, step: int, size: int = GRID) -> dict:
    """Q(s_step, a) over dx by dy (the stored dz and terminate), gripper open and closed."""
    _episode(session, episode_id, step)
    model = model_of(checkpoint)
    batch = transitions_of(session, [episode_id]).episode(episode_id)
    stored = batch["actions"][step]
    axis = lambda k: np.unique(np.r_[np.linspace(-MAX_DELTA, MAX_DELTA, size), stored[k]])  # noqa: E731
    dx, dy = axis(0), axis(1)
    grid = np.array([[x, y, stored[2], g, stored[4]] for g in (0.0, 1.0) for y in dy for x in dx], np.float32)
    obs = {key: np.repeat(value[step:step + 1], len(grid), axis=0) for key, value in batch["observations"].items()}
    q = model.q(obs, grid).reshape(2, len(dy), len(dx))
    return {"checkpoint_id": checkpoint.id, "episode_id": episode_id, "step": step,
            "dx": dx.tolist(), "dy": dy.tolist(), "dz": float(stored[2]),
            "q_open": q[0].tolist(), "q_closed": q[1].tolist(),
            "stored": {**dict(zip(ACTION_FIELDS, map(float, stored))),
                       "q": float(q[int(stored[3] > 0.5), int(np.searchsorted(dy, stored[1])),
                                    int(np.searchsorted(dx, stored[0]))])}}


def _history(batch: dict, step: int) -> list[dict]:
    """The frame stack the data holds for observation `step` (o_0 repeated before the start),
    as the policy's history: its four observations, oldest first."""
    stack = {key: value[step] for key, value in batch["observations"].items()}
    return [{key: value[i] for key, value in stack.items()} for i in range(FRAME_STACK)]


def monte_carlo(session: Session, checkpoint: Checkpoint, episode_id: int, step: int, rollouts: int,
                seed: int = 0, action: Mapping[str, float] | None = None,
                on_rollout: Callable[[int, dict], None] | None = None) -> dict:
    """Play on from step `step` `rollouts` times: the first action the stored one (or
    `action`), then the policy's draws; each rollout's discounted return, and their mean."""
    model = model_of(checkpoint)
    if "critic" not in model.params:
        raise ValueError(f"checkpoint: {checkpoint.id} was trained with {checkpoint.algo}, which learns no Q")
    first = dict(stored_actions(session, episode_id)[step] if action is None else action)
    batch = transitions_of(session, [episode_id]).episode(episode_id)
    history = _history(batch, step)
    env, stand = restored_env(session, episode_id, step)
    returns, successes = [], 0
    try:
        for r in range(rollouts):
            stand()
            actor = PolicyActor(model, sample=True, seed=seed + r)
            actor.history = deque(history, maxlen=FRAME_STACK)
            rewards, masks, chosen, info = [], [], parse_action(first), {}
            while True:
                obs, reward, terminated, truncated, info = env.step(chosen)
                rewards.append(reward)
                masks.append(0.0 if terminated or truncated else 1.0)
                if env.done:
                    break
                chosen = actor(obs)
            returns.append(float(returns_to_go(np.array(rewards), np.array(masks), model.config.gamma)[0]))
            successes += bool(info["success"])
            if on_rollout is not None:
                on_rollout(r, {"rollout": r, "return": returns[-1], "success": bool(info["success"]),
                               "steps": len(rewards)})
    finally:
        env.close()
    obs = {key: value[step:step + 1] for key, value in batch["observations"].items()}
    q_row = float(model.q(obs, np.array([[first[k] for k in ACTION_FIELDS]], np.float32))[0])
    return {"checkpoint_id": checkpoint.id, "episode_id": episode_id, "step": step, "action": first,
            "rollouts": rollouts, "seed": seed, "returns": returns, "successes": successes,
            "mean_return": float(np.mean(returns)),
            "se": float(np.std(returns, ddof=1) / np.sqrt(rollouts)) if rollouts > 1 else None, "q": q_row}

