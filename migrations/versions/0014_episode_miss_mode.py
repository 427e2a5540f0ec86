"""episodes.miss_mode: how a scripted VBT episode missed on purpose (premature, near, far)

Revision ID: 0014
Revises: 0013
Create Date: 2026-12-18
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0014"
down_revision = "0013"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("episodes") as batch:
        batch.add_column(sa.Column("miss_mode", sa.String(length=16), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("episodes") as batch:
        batch.drop_column("miss_mode")
