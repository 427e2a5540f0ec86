"""jobs of kind 'reproduce': the paper's study run by a worker (vbt reproduce)

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-15
"""

from __future__ import annotations

from alembic import op

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None


def _kinds(kinds: tuple[str, ...]) -> None:
    with op.batch_alter_table("jobs") as batch:
        batch.drop_constraint(op.f("ck_jobs_kind"), type_="check")
        batch.create_check_constraint("kind", "kind IN (" + ", ".join(f"'{k}'" for k in kinds) + ")")


def upgrade() -> None:
    _kinds(("train", "analyze", "evaluate", "reproduce"))


def downgrade() -> None:
    op.execute("DELETE FROM jobs WHERE kind = 'reproduce'")
    _kinds(("train", "analyze", "evaluate"))
