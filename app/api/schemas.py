"""Public request and response shapes, kept apart from the table models."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, StrictBool

Role = Literal["operator", "labeler", "researcher", "admin"]


class UserOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    name: str
    role: str
    created_at: datetime


class UserCreate(BaseModel):
    name: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9._-]+$")
    role: Role


class UserCreated(UserOut):
    token: str = Field(description="shown once; stored only as a hash")


class KeyEventOut(BaseModel):
    step: int
    kind: str


class EpisodeOut(BaseModel):
    id: int
    protocol: str
    status: str
    operator: str | None
    seed: int
    num_steps: int
    success: bool | None
    lift_fraction: float | None
    key_events: list[KeyEventOut]


class Health(BaseModel):
    status: Literal["ok"]
    database: str


# Labeling. What a labeler receives (LabelNext, VoteOut) holds nothing about how an episode was
# made or what others voted: no protocol, operator, policy, length or ground truth.

class VoteIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    success: StrictBool = Field(description="true: the final frames show success; false: failure")


class Tally(BaseModel):
    votes: int
    success: int
    failure: int


class FrameImages(BaseModel):
    wrist: str
    overhead: str


class LabelItem(BaseModel):
    episode_id: int
    final: FrameImages
    recent: list[FrameImages] = Field(description="frames before the final one, nearest first")


class LabelNext(BaseModel):
    item: LabelItem | None
    remaining: int = Field(description="episodes this labeler may still vote on, skipped ones included")
    tally: Tally


class VoteOut(BaseModel):
    episode_id: int
    success: bool
    tally: Tally


class EpisodeLabel(BaseModel):
    episode_id: int
    decided: bool
    success: bool | None = Field(description="the majority of three votes; null until decided")
    votes: int
    success_votes: int
    round: int = Field(description="1 for the first three votes, +1 per admin reopen; 0: not queued")


class ReopenIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    reason: str = Field(min_length=1, max_length=255)


class LabelerStats(BaseModel):
    labeler: str
    votes: int
    decided_votes: int
    agreement_with_majority: float | None
    agreement_with_simulator: float | None


class LabelStats(BaseModel):
    queued: int
    decided: int
    unanimous: int
    split: int
    fleiss_kappa: float | None = Field(description="over decided episodes; null when undefined")
    majority_vs_simulator: float | None = Field(description="share of decided episodes where the majority "
                                                            "matches the simulator's ground truth")
    simulator_compared: int
    labelers: list[LabelerStats]


class LabelerVote(BaseModel):
    labeler: str
    success: bool


class Disagreement(BaseModel):
    episode_id: int
    protocol: str
    majority: bool
    simulator: bool | None
    votes: list[LabelerVote]
    final: FrameImages
