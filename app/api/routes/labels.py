"""Labeling: the blinded queue and votes for labelers (and operators, on others' episodes);
labels, quality figures and reopening for researchers and admins. The rules live in
app.db.votes. Voters know items by opaque key only, and every refusal they can meet is the same
404 (a distinct "decided" or "yours" would leak what others did); admins get 404 / 409."""

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Annotated, Literal

from fastapi import APIRouter, Depends, HTTPException, Path, Query, Response, status

from app.api.deps import (READERS, AdminUser, CurrentUser, DbId, LabelKey, PageDep, QueryLabelKey, ResearcherUser,
                          SessionDep)
from app.api.schemas import (Disagreement, EpisodeLabel, FrameImages, LabelItem, LabelNext, LabelStats, ReopenIn,
                             SuccessModelOut, SuccessModelStatus, Tally, VoteIn, VoteOut)
from app.db import label_quality, label_queue, votes
from app.db.flags import flag_episode
from app.db.success_models import latest_model
from app.db.models import CAMERAS, User
from app.settings import get_settings
from vbt_core.data.flags import THRESHOLDS

router = APIRouter(tags=["labels"])
def voter(user: CurrentUser) -> User:
    """Labelers; operators too where VBT_OPERATORS_VOTE allows it; never admins or researchers,
    who see protocols, operators and A/B assignments."""
    if user.role == "labeler" or (user.role == "operator" and get_settings().operators_vote):
        return user
    allowed = "labelers" + (" and operators" if get_settings().operators_vote else
                            " (operators too if VBT_OPERATORS_VOTE is set)")
    raise HTTPException(status.HTTP_403_FORBIDDEN, f"role {user.role!r} may not vote: votes are for {allowed}, "
                                                   "who never see how an episode was made")


VoterUser = Annotated[User, Depends(voter)]
REFUSAL_STATUS = {"missing": status.HTTP_404_NOT_FOUND, "conflict": status.HTTP_409_CONFLICT}
NOT_OPEN = ("label item: not open to you (ask /api/labels/next; an item can be voted on once, "
            "changed until decided, and only once the queue has served it to you)")


@contextmanager
def _rules() -> Iterator[None]:
    try:
        yield
    except votes.Refused as refused:
        raise HTTPException(REFUSAL_STATUS[refused.reason], str(refused)) from None


def _images(key: str, back: int) -> FrameImages:
    """Frame URLs by the request's random key: nothing in them about the episode."""
    return FrameImages(**{camera: f"/api/labels/frames/{key}/{back}/{camera}" for camera in CAMERAS})


@router.get("/labels/next", response_model=LabelNext)
def next_episode(session: SessionDep, user: VoterUser,
                 skip: list[QueryLabelKey] = Query(default=[], max_length=label_queue.MAX_SKIPS,
                                                   description="item keys skipped in this sitting")) -> LabelNext:
    """The next item in the caller's own order that they may still vote on (final frames
    only), their own tally. Items the success model is least sure of come first
    (VBT_LABEL_QUEUE_UNCERTAINTY_FIRST); nothing served says what it predicted."""
    label_queue.refresh_queue(session)
    request = label_queue.next_request(session, user, skip, get_settings().label_queue_uncertainty_first)
    session.commit()  # the lease
    item = None
    if request is not None:
        item = LabelItem(key=request.key, final=_images(request.key, 0),
                         recent=[_images(request.key, back) for back in range(1, label_queue.RECENT_FRAMES + 1)])
    return LabelNext(item=item, remaining=label_queue.open_count(session, user),
                     tally=Tally(**votes.tally(session, user)))


@router.get("/labels/frames/{key}/{back}/{camera}", response_class=Response,
            responses={200: {"content": {"image/png": {}}}})
def frame(key: LabelKey, camera: Literal[*CAMERAS], session: SessionDep, user: CurrentUser,
          back: int = Path(ge=0, le=label_queue.RECENT_FRAMES, description="frames before the final one")) -> Response:
    """A frame of a queued item, at the one size labelers see: researchers and admins any
    item's, others only those the queue served them."""
    png = label_queue.queued_frame_png(session, key, camera, back, get_settings().label_frame_size,
                                       viewer=None if user.role in READERS else user)
    if png is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, "frame: not found")
    return Response(png, media_type="image/png", headers={"Cache-Control": "private, max-age=3600"})


def _voting(session: SessionDep, key: str, user: User, cast, success: bool) -> VoteOut:
    """`cast` (votes.cast_vote or change_vote) on the item leased to `user` under `key`."""
    label_queue.refresh_queue(session)
    request = label_queue.leased(session, key, user)
    try:
        if request is None:
            raise votes.Refused("missing", NOT_OPEN)
        vote = cast(session, request.episode_id, user, success)
    except votes.Refused:
        session.rollback()
        raise HTTPException(status.HTTP_404_NOT_FOUND, NOT_OPEN) from None
    if votes.episode_label(session, request.episode_id).decided:
        flag_episode(session, request.episode_id)  # the majority against the simulator's verdict
    session.commit()
    return VoteOut(key=key, success=vote.success, tally=Tally(**votes.tally(session, user)))


@router.post("/labels/{key}/vote", response_model=VoteOut, status_code=status.HTTP_201_CREATED)
def vote(key: LabelKey, body: VoteIn, session: SessionDep, user: VoterUser) -> VoteOut:
    """Cast the caller's one vote on an item the queue served them."""
    return _voting(session, key, user, votes.cast_vote, body.success)


@router.put("/labels/{key}/vote", response_model=VoteOut)
def change_vote(key: LabelKey, body: VoteIn, session: SessionDep, user: VoterUser) -> VoteOut:
    """Change the caller's vote, until the item is decided."""
    return _voting(session, key, user, votes.change_vote, body.success)


@router.get("/episodes/{episode_id}/label", response_model=EpisodeLabel)
def episode_label(episode_id: DbId, session: SessionDep, _: ResearcherUser) -> EpisodeLabel:
    label = votes.episode_label(session, episode_id)
    if label is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"episode {episode_id}: not found")
    return EpisodeLabel.model_validate(label)


@router.post("/episodes/{episode_id}/label/reopen", response_model=EpisodeLabel)
def reopen(episode_id: DbId, body: ReopenIn, session: SessionDep, admin: AdminUser) -> EpisodeLabel:
    """Withdraw the episode's votes (kept in the audit trail) and queue it for three new ones."""
    with _rules():
        label = votes.reopen(session, episode_id, admin, body.reason)
    flag_episode(session, episode_id)
    session.commit()
    return EpisodeLabel.model_validate(label)


@router.get("/labels/stats", response_model=LabelStats)
def stats(session: SessionDep, _: ResearcherUser) -> LabelStats:
    label_queue.refresh_queue(session)
    return LabelStats(**label_quality.label_stats(session))


@router.get("/labels/disagreements", response_model=list[Disagreement])
def disagreements(session: SessionDep, _: ResearcherUser, page: PageDep, response: Response) -> list[Disagreement]:
    """Decided episodes whose votes split 2-1."""
    return [Disagreement(**{k: v for k, v in d.items() if k != "key"}, final=_images(d["key"], 0))
            for d in page.of(response, label_quality.disagreements(session))]


@router.get("/labels/success-model", response_model=SuccessModelStatus)
def success_model(session: SessionDep, _: ResearcherUser) -> SuccessModelStatus:
    """The newest success model's held-out accuracy and calibration (POST /api/jobs with
    kind "success" trains one)."""
    model = latest_model(session)
    out = None if model is None else SuccessModelOut(id=model.id, job_id=model.job_id, created_at=model.created_at,
                                                     trained_on=model.trained_on,
                                                     **{**model.metrics, "confident": THRESHOLDS.model_confident})
    return SuccessModelStatus(model=out, uncertainty_first=get_settings().label_queue_uncertainty_first)
