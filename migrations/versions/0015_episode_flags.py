"""episode_flags, episodes.flagged_at: quality flags on every episode (what to look at, its
steps and why), computed when an episode is saved and by `vbt flags backfill`; the audit
action flags_dismissed (a reviewer kept a flagged episode)

Revision ID: 0015
Revises: 0014
Create Date: 2026-12-19
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0015"
down_revision = "0014"
branch_labels = None
depends_on = None

AUDIT_ACTIONS = ("user_created", "token_rotated", "token_revoked", "label_reopened", "job_cancelled",
                 "episode_trashed", "episode_restored", "trash_emptied")
NAMES = ("idle", "jitter", "chatter", "slip", "edge_stall", "timeout", "conformance", "operator_vs_sim",
         "label_vs_sim")


def _audit_actions(actions: tuple[str, ...]) -> None:
    with op.batch_alter_table("audit_events") as batch:
        batch.drop_constraint(op.f("ck_audit_events_action"), type_="check")
        batch.create_check_constraint("action", "action IN (" + ", ".join(f"'{a}'" for a in actions) + ")")


def upgrade() -> None:
    _audit_actions((*AUDIT_ACTIONS, "flags_dismissed"))
    with op.batch_alter_table("episodes") as batch:
        batch.add_column(sa.Column("flagged_at", sa.DateTime(timezone=True), nullable=True))
    op.create_table(
        "episode_flags",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("episode_id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(length=32), nullable=False),
        sa.Column("start_step", sa.Integer(), nullable=False),
        sa.Column("end_step", sa.Integer(), nullable=False),
        sa.Column("reason", sa.String(length=255), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("dismissed_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("dismissed_by", sa.Integer(), nullable=True),
        sa.CheckConstraint(f"name IN ({', '.join(repr(n) for n in NAMES)})", name=op.f("ck_episode_flags_name")),
        sa.ForeignKeyConstraint(["episode_id"], ["episodes.id"], name=op.f("fk_episode_flags_episode_id_episodes"),
                                ondelete="CASCADE"),
        sa.ForeignKeyConstraint(["dismissed_by"], ["users.id"], name=op.f("fk_episode_flags_dismissed_by_users"),
                                ondelete="SET NULL"),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_episode_flags")),
    )
    op.create_index(op.f("ix_episode_flags_episode_id"), "episode_flags", ["episode_id"])
    op.create_index(op.f("ix_episode_flags_name"), "episode_flags", ["name"])


def downgrade() -> None:
    op.drop_index(op.f("ix_episode_flags_name"), table_name="episode_flags")
    op.drop_index(op.f("ix_episode_flags_episode_id"), table_name="episode_flags")
    op.drop_table("episode_flags")
    with op.batch_alter_table("episodes") as batch:
        batch.drop_column("flagged_at")
    op.execute("DELETE FROM audit_events WHERE action = 'flags_dismissed'")
    _audit_actions(AUDIT_ACTIONS)
