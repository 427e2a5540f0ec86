"""Checkpoints and what their value functions say (paper Figs. 4-6), as JSON (researchers)."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Query, Response, status

from app.api.deps import DATASET_NAME, MAX_ID, DbId, PageDep, QueryId, ResearcherUser, SessionDep
from app.api.schemas import Calibration, CheckpointOut, EpisodeValues, KeyStepSummary, QGrid, QHistograms
from app.db.jobs import list_checkpoints
from app.db.models import Checkpoint
from app.services import analysis, branch

router = APIRouter(prefix="/checkpoints", tags=["checkpoints"])


def _checkpoint(session, checkpoint_id: int) -> Checkpoint:
    found = session.get(Checkpoint, checkpoint_id)
    if found is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"checkpoint {checkpoint_id}: not found")
    return found


def _computed(compute):
    """LookupError (no such episode or dataset), ValueError (BC learns no Q) and TrainingOverlap
    (episodes a compared checkpoint trained on) become 4xx."""
    try:
        return compute()
    except analysis.TrainingOverlap as error:
        raise HTTPException(status.HTTP_409_CONFLICT, str(error)) from None
    except LookupError as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error).strip("'\"")) from None
    except ValueError as error:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_ENTITY, str(error)) from None


@router.get("", response_model=list[CheckpointOut])
def list_(session: SessionDep, _: ResearcherUser, page: PageDep, response: Response):
    return page.of(response, list_checkpoints(session))


KEY_STEPS_DATASET = "whose held-out vbt episodes; default the (first) checkpoint's own version"


@router.get("/key-steps", response_model=list[KeyStepSummary])
def compared_key_steps(session: SessionDep, _: ResearcherUser,
                       checkpoint: list[QueryId] = Query(min_length=1, max_length=16, description="checkpoint ids, compared"),
                       dataset: str | None = Query(None, pattern=DATASET_NAME, max_length=128, description=KEY_STEPS_DATASET),
                       version: int | None = Query(None, ge=1, le=MAX_ID)):
    checkpoints = [_checkpoint(session, checkpoint_id) for checkpoint_id in checkpoint]
    return _computed(lambda: analysis.key_step_comparison(session, checkpoints, dataset, version))


@router.get("/{checkpoint_id}/values", response_model=EpisodeValues)
def episode_values(checkpoint_id: DbId, session: SessionDep, _: ResearcherUser,
                   episode: int = Query(ge=1, le=MAX_ID, description="episode id")):
    checkpoint = _checkpoint(session, checkpoint_id)
    return _computed(lambda: analysis.episode_values(session, checkpoint, episode))


@router.get("/{checkpoint_id}/key-steps", response_model=KeyStepSummary)
def key_steps(checkpoint_id: DbId, session: SessionDep, _: ResearcherUser,
              dataset: str | None = Query(None, pattern=DATASET_NAME, max_length=128, description=KEY_STEPS_DATASET),
              version: int | None = Query(None, ge=1, le=MAX_ID)):
    checkpoint = _checkpoint(session, checkpoint_id)
    return _computed(lambda: analysis.key_step_comparison(session, [checkpoint], dataset, version)[0])


@router.get("/{checkpoint_id}/q-histogram", response_model=QHistograms)
def q_histogram(checkpoint_id: DbId, session: SessionDep, _: ResearcherUser,
                bins: int = Query(30, ge=2, le=200)):
    checkpoint = _checkpoint(session, checkpoint_id)
    return _computed(lambda: analysis.q_histograms(session, checkpoint, bins))


@router.get("/{checkpoint_id}/calibration", response_model=Calibration)
def calibration(checkpoint_id: DbId, session: SessionDep, _: ResearcherUser,
                dataset: str | None = Query(None, pattern=DATASET_NAME, max_length=128,
                                              description="whose held-out episodes; default the checkpoint's own version"),
                version: int | None = Query(None, ge=1, le=MAX_ID),
                bins: int = Query(10, ge=2, le=100)):
    checkpoint = _checkpoint(session, checkpoint_id)
    return _computed(lambda: analysis.checkpoint_calibration(session, checkpoint, dataset, version, bins))


@router.get("/{checkpoint_id}/q-grid", response_model=QGrid)
def q_grid(checkpoint_id: DbId, session: SessionDep, _: ResearcherUser,
           episode: int = Query(ge=1, le=MAX_ID, description="episode id"),
           step: int = Query(ge=0, le=10_000, description="the observation before this action"),
           size: int = Query(branch.GRID, ge=3, le=41, description="cells a side over +-5 cm")):
    checkpoint = _checkpoint(session, checkpoint_id)
    return _computed(lambda: branch.q_grid(session, checkpoint, episode, step, size))
