"""An episode's stored steps as the protocol follows them: the action, the tool position after
it and the simulator's info. Resuming an episode (app/db/recorder.py) and flagging one
(app/db/flags.py) read the same rows."""

from __future__ import annotations

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.db.models import Frame, Step
from vbt_core.contract import ACTION_FIELDS
from vbt_core.protocols.runner import PastStep


def past_steps(session: Session, episode_id: int) -> list[PastStep]:
    rows = session.execute(
        select(Step.dx, Step.dy, Step.dz, Step.gripper, Step.terminate, Step.info, Frame.ee_x, Frame.ee_y, Frame.ee_z)
        .join(Frame, (Frame.episode_id == Step.episode_id) & (Frame.index == Step.index + 1))
        .where(Step.episode_id == episode_id).order_by(Step.index)).all()
    return [PastStep(dict(zip(ACTION_FIELDS, row[:5])), np.array(row[6:9]), row[5]) for row in rows]


def first_ee(session: Session, episode_id: int) -> np.ndarray:
    """The tool's position in the episode's first observation (frame 0)."""
    row = session.execute(select(Frame.ee_x, Frame.ee_y, Frame.ee_z)
                          .where(Frame.episode_id == episode_id, Frame.index == 0)).one()
    return np.array(row)
