"""labeling: label requests (the queue), votes (three slots per episode), vote audit trail

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-13
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None


def _fk(table: str, column: str, target: str, ondelete: str) -> sa.ForeignKeyConstraint:
    return sa.ForeignKeyConstraint([column], [f"{target}.id"], ondelete=ondelete,
                                   name=op.f(f"fk_{table}_{column}_{target}"))


def upgrade() -> None:
    op.create_table(
        "label_requests",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("episode_id", sa.Integer(), nullable=False),
        sa.Column("key", sa.String(length=32), nullable=False),
        sa.Column("kind", sa.String(length=16), nullable=False),
        sa.Column("num_votes", sa.Integer(), nullable=False),
        sa.Column("round", sa.Integer(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("updated_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("decided_at", sa.DateTime(timezone=True), nullable=True),
        sa.CheckConstraint("kind IN ('collection', 'evaluation')", name=op.f("ck_label_requests_kind")),
        sa.CheckConstraint("num_votes BETWEEN 0 AND 3", name=op.f("ck_label_requests_num_votes")),
        _fk("label_requests", "episode_id", "episodes", "CASCADE"),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_label_requests")),
        sa.UniqueConstraint("episode_id", name=op.f("uq_label_requests_episode_id")),
        sa.UniqueConstraint("key", name=op.f("uq_label_requests_key")),
    )
    op.create_table(
        "votes",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("episode_id", sa.Integer(), nullable=False),
        sa.Column("labeler_id", sa.Integer(), nullable=False),
        sa.Column("slot", sa.Integer(), nullable=False),
        sa.Column("success", sa.Boolean(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("updated_at", sa.DateTime(timezone=True), nullable=False),
        sa.CheckConstraint("slot BETWEEN 1 AND 3", name=op.f("ck_votes_slot")),
        _fk("votes", "episode_id", "episodes", "CASCADE"),
        _fk("votes", "labeler_id", "users", "RESTRICT"),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_votes")),
        sa.UniqueConstraint("episode_id", "labeler_id", name=op.f("uq_votes_episode_id_labeler_id")),
        sa.UniqueConstraint("episode_id", "slot", name=op.f("uq_votes_episode_id_slot")),
    )
    op.create_index(op.f("ix_votes_labeler_id"), "votes", ["labeler_id"])
    op.create_table(
        "vote_events",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("episode_id", sa.Integer(), nullable=False),
        sa.Column("labeler_id", sa.Integer(), nullable=False),
        sa.Column("actor_id", sa.Integer(), nullable=False),
        sa.Column("action", sa.String(length=16), nullable=False),
        sa.Column("success", sa.Boolean(), nullable=False),
        sa.Column("round", sa.Integer(), nullable=False),
        sa.Column("reason", sa.String(length=255), nullable=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.CheckConstraint("action IN ('cast', 'changed', 'withdrawn')", name=op.f("ck_vote_events_action")),
        _fk("vote_events", "episode_id", "episodes", "CASCADE"),
        _fk("vote_events", "labeler_id", "users", "RESTRICT"),
        _fk("vote_events", "actor_id", "users", "RESTRICT"),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_vote_events")),
    )
    op.create_index(op.f("ix_vote_events_episode_id"), "vote_events", ["episode_id"])


def downgrade() -> None:
    for table in ("vote_events", "votes", "label_requests"):
        op.drop_table(table)
