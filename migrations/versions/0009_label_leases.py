"""label_leases: the queue items served to each labeler, the only ones they may see or vote on

Revision ID: 0009
Revises: 0008
Create Date: 2026-12-17
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0009"
down_revision = "0008"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "label_leases",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("request_id", sa.Integer(), nullable=False),
        sa.Column("labeler_id", sa.Integer(), nullable=False),
        sa.Column("served_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(["request_id"], ["label_requests.id"],
                                name=op.f("fk_label_leases_request_id_label_requests"), ondelete="CASCADE"),
        sa.ForeignKeyConstraint(["labeler_id"], ["users.id"],
                                name=op.f("fk_label_leases_labeler_id_users"), ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_label_leases")),
        sa.UniqueConstraint("request_id", "labeler_id", name=op.f("uq_label_leases_request_id_labeler_id")),
    )
    op.create_index(op.f("ix_label_leases_labeler_id"), "label_leases", ["labeler_id"])
    # Votes cast before leases existed were cast on items the queue served.
    op.execute("INSERT INTO label_leases (request_id, labeler_id, served_at) "
               "SELECT r.id, v.labeler_id, v.created_at FROM votes v JOIN label_requests r ON r.episode_id = v.episode_id")


def downgrade() -> None:
    op.drop_index(op.f("ix_label_leases_labeler_id"), table_name="label_leases")
    op.drop_table("label_leases")
