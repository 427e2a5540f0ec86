"""the artifact store (app/artifacts.py): checkpoints name their artifact (the key of their
tar), so a process on another machine loads them (rows made before keep their local path
only); the job kind "export" (an export written to the store by a worker)

Revision ID: 0017
Revises: 0016
Create Date: 2026-12-20
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0017"
down_revision = "0016"
branch_labels = None
depends_on = None

KINDS = ("train", "analyze", "evaluate", "reproduce", "success")


def _kinds(values: tuple[str, ...]) -> None:
    with op.batch_alter_table("jobs") as batch:
        batch.drop_constraint(op.f("ck_jobs_kind"), type_="check")
        batch.create_check_constraint("kind", "kind IN (" + ", ".join(f"'{v}'" for v in values) + ")")


def upgrade() -> None:
    with op.batch_alter_table("checkpoints") as batch:
        batch.add_column(sa.Column("artifact", sa.String(length=256), nullable=True))
    _kinds((*KINDS, "export"))


def downgrade() -> None:
    op.execute("DELETE FROM jobs WHERE kind = 'export'")
    _kinds(KINDS)
    with op.batch_alter_table("checkpoints") as batch:
        batch.drop_column("artifact")
