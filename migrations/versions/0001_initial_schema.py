"""initial schema: users, episodes, steps, frames, key events, datasets

Revision ID: 0001
Revises:
Create Date: 2026-12-12
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0001"
down_revision = None
branch_labels = None
depends_on = None


def _episode_fk(table: str, ondelete: str) -> sa.ForeignKeyConstraint:
    return sa.ForeignKeyConstraint(["episode_id"], ["episodes.id"], ondelete=ondelete,
                                   name=op.f(f"fk_{table}_episode_id_episodes"))


def upgrade() -> None:
    op.create_table(
        "users",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(length=64), nullable=False),
        sa.Column("role", sa.String(length=16), nullable=False),
        sa.Column("token_hash", sa.String(length=255), nullable=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.CheckConstraint("role IN ('operator', 'labeler', 'researcher', 'admin')",
                           name=op.f("ck_users_role")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_users")),
        sa.UniqueConstraint("name", name=op.f("uq_users_name")),
    )
    op.create_table(
        "datasets",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(length=128), nullable=False),
        sa.Column("version", sa.Integer(), nullable=False),
        sa.Column("label_source", sa.String(length=16), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("spec", sa.JSON(), nullable=False),
        sa.CheckConstraint("label_source IN ('simulator', 'operator', 'majority')",
                           name=op.f("ck_datasets_label_source")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_datasets")),
        sa.UniqueConstraint("name", "version", name=op.f("uq_datasets_name_version")),
    )
    op.create_table(
        "episodes",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("protocol", sa.String(length=32), nullable=False),
        sa.Column("operator_id", sa.Integer(), nullable=False),
        sa.Column("seed", sa.BigInteger(), nullable=False),
        sa.Column("sim_config", sa.JSON(), nullable=False),
        sa.Column("status", sa.String(length=16), nullable=False),
        sa.Column("success", sa.Boolean(), nullable=True),
        sa.Column("lift_fraction", sa.Float(), nullable=True),
        sa.Column("operator_success", sa.Boolean(), nullable=True),
        sa.Column("num_steps", sa.Integer(), nullable=False),
        sa.Column("started_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("ended_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("recorder", sa.String(length=128), nullable=True),
        sa.CheckConstraint("status IN ('recording', 'complete', 'discarded', 'incomplete')",
                           name=op.f("ck_episodes_status")),
        sa.ForeignKeyConstraint(["operator_id"], ["users.id"], ondelete="RESTRICT",
                                name=op.f("fk_episodes_operator_id_users")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_episodes")),
    )
    op.create_index(op.f("ix_episodes_operator_id"), "episodes", ["operator_id"])
    op.create_index(op.f("ix_episodes_protocol"), "episodes", ["protocol"])
    op.create_index(op.f("ix_episodes_status"), "episodes", ["status"])
    op.create_table(
        "steps",
        sa.Column("episode_id", sa.Integer(), nullable=False),
        sa.Column("index", sa.Integer(), nullable=False),
        sa.Column("dx", sa.Float(), nullable=False),
        sa.Column("dy", sa.Float(), nullable=False),
        sa.Column("dz", sa.Float(), nullable=False),
        sa.Column("gripper", sa.Float(), nullable=False),
        sa.Column("terminate", sa.Float(), nullable=False),
        sa.Column("reward", sa.Float(), nullable=False),
        sa.Column("terminal", sa.Boolean(), nullable=False),
        sa.Column("truncated", sa.Boolean(), nullable=False),
        sa.Column("phase", sa.String(length=32), nullable=False),
        sa.Column("physics", sa.LargeBinary(), nullable=False),
        sa.Column("info", sa.JSON(), nullable=False),
        _episode_fk("steps", "CASCADE"),
        sa.PrimaryKeyConstraint("episode_id", "index", name=op.f("pk_steps")),
    )
    op.create_table(
        "frames",
        sa.Column("episode_id", sa.Integer(), nullable=False),
        sa.Column("index", sa.Integer(), nullable=False),
        sa.Column("wrist", sa.LargeBinary(), nullable=False),
        sa.Column("overhead", sa.LargeBinary(), nullable=False),
        sa.Column("ee_x", sa.Float(), nullable=False),
        sa.Column("ee_y", sa.Float(), nullable=False),
        sa.Column("ee_z", sa.Float(), nullable=False),
        sa.Column("gripper_closed", sa.Boolean(), nullable=False),
        _episode_fk("frames", "CASCADE"),
        sa.PrimaryKeyConstraint("episode_id", "index", name=op.f("pk_frames")),
    )
    op.create_table(
        "key_events",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("episode_id", sa.Integer(), nullable=False),
        sa.Column("step", sa.Integer(), nullable=False),
        sa.Column("kind", sa.String(length=32), nullable=False),
        _episode_fk("key_events", "CASCADE"),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_key_events")),
        sa.UniqueConstraint("episode_id", "step", "kind",
                            name=op.f("uq_key_events_episode_id_step_kind")),
    )
    op.create_index(op.f("ix_key_events_episode_id"), "key_events", ["episode_id"])
    op.create_table(
        "dataset_episodes",
        sa.Column("dataset_id", sa.Integer(), nullable=False),
        sa.Column("episode_id", sa.Integer(), nullable=False),
        sa.Column("split", sa.String(length=8), nullable=False),
        sa.CheckConstraint("split IN ('train', 'heldout')", name=op.f("ck_dataset_episodes_split")),
        sa.ForeignKeyConstraint(["dataset_id"], ["datasets.id"], ondelete="CASCADE",
                                name=op.f("fk_dataset_episodes_dataset_id_datasets")),
        _episode_fk("dataset_episodes", "RESTRICT"),
        sa.PrimaryKeyConstraint("dataset_id", "episode_id", name=op.f("pk_dataset_episodes")),
    )
    op.create_index(op.f("ix_dataset_episodes_episode_id"), "dataset_episodes", ["episode_id"])


def downgrade() -> None:
    for table in ("dataset_episodes", "key_events", "frames", "steps", "episodes", "datasets", "users"):
        op.drop_table(table)
