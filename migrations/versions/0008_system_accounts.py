"""users.system marks the product's own accounts (scripted, evaluator): names alone no longer
make an account the system's

Revision ID: 0008
Revises: 0007
Create Date: 2026-12-15
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0008"
down_revision = "0007"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("users") as batch:
        batch.add_column(sa.Column("system", sa.Boolean(), nullable=False, server_default=sa.false()))
    # The accounts the product made for itself: those names, and no token to log in with.
    op.execute("UPDATE users SET system = TRUE WHERE name IN ('scripted', 'evaluator') AND token_hash IS NULL")


def downgrade() -> None:
    with op.batch_alter_table("users") as batch:
        batch.drop_column("system")
