"""episodes.heartbeat_at: a recording episode whose writer stopped beating is swept to
incomplete (episodes.recorder, once "host:pid", which containers reuse, now holds the writing
recorder's random token: only it writes the episode)

Revision ID: 0012
Revises: 0011
Create Date: 2026-12-17
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0012"
down_revision = "0011"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("episodes") as batch:
        batch.add_column(sa.Column("heartbeat_at", sa.DateTime(timezone=True), nullable=True))
    # Episodes recording now have no heartbeat: the first sweep finds them, as a restart did.


def downgrade() -> None:
    with op.batch_alter_table("episodes") as batch:
        batch.drop_column("heartbeat_at")
