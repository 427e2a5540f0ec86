"""Public request and response shapes, kept apart from the table models."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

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
