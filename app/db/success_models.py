"""Success models in the store: the newest one's predictions, and how certain it is of each
queued item (what the labeling queue orders by). Callers commit."""

from __future__ import annotations

from collections.abc import Sequence

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.db.models import SuccessModel, SuccessPrediction

# The queue orders by certainty in this many bands (|P - 0.5| * 2, cut in equal parts), and
# by each labeler's own random order within a band: a labeler's order says how sure the model
# was to within a band, never which way it leans (P and 1 - P fall in the same band).
CERTAINTY_BANDS = 4


def latest_model(session: Session) -> SuccessModel | None:
    return session.scalar(select(SuccessModel).order_by(SuccessModel.id.desc()).limit(1))


def predictions(session: Session, episode_ids: Sequence[int] | None = None) -> dict[int, float]:
    """{episode id: P(success)} from the newest model (empty with no model)."""
    newest = select(func.max(SuccessModel.id)).scalar_subquery()
    query = select(SuccessPrediction.episode_id, SuccessPrediction.p_success).where(SuccessPrediction.model_id == newest)
    if episode_ids is not None:
        query = query.where(SuccessPrediction.episode_id.in_(list(episode_ids)))
    return dict(session.execute(query).all())


def certainty_band(p: float | None) -> int:
    """0 (least sure, or never predicted: an episode saved after the model) .. CERTAINTY_BANDS - 1."""
    if p is None:
        return 0
    return min(int(abs(p - 0.5) * 2 * CERTAINTY_BANDS), CERTAINTY_BANDS - 1)
