"""success_models, success_predictions: the success classifier a `success` job trains on
decided majority labels, and its P(success) per episode (it orders the labeling queue);
the flag model_vs_label (a decided majority the model confidently contradicts); the label
source "triaged" (the majority where decided, else the model's prediction)

Revision ID: 0016
Revises: 0015
Create Date: 2026-12-20
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0016"
down_revision = "0015"
branch_labels = None
depends_on = None

KINDS = ("train", "analyze", "evaluate", "reproduce")
LABEL_SOURCES = ("simulator", "operator", "majority")
FLAGS = ("idle", "jitter", "chatter", "slip", "edge_stall", "timeout", "conformance", "operator_vs_sim",
         "label_vs_sim")


def _check(table: str, column: str, values: tuple[str, ...]) -> None:
    with op.batch_alter_table(table) as batch:
        batch.drop_constraint(op.f(f"ck_{table}_{column}"), type_="check")
        batch.create_check_constraint(column, f"{column} IN (" + ", ".join(f"'{v}'" for v in values) + ")")


def upgrade() -> None:
    _check("jobs", "kind", (*KINDS, "success"))
    _check("episode_flags", "name", (*FLAGS, "model_vs_label"))
    _check("datasets", "label_source", (*LABEL_SOURCES, "triaged"))
    op.create_table(
        "success_models",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("job_id", sa.Integer(), nullable=True),
        sa.Column("path", sa.String(length=1024), nullable=False),
        sa.Column("trained_on", sa.Integer(), nullable=False),
        sa.Column("metrics", sa.JSON(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(["job_id"], ["jobs.id"], name=op.f("fk_success_models_job_id_jobs"), ondelete="SET NULL"),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_success_models")),
    )
    op.create_index(op.f("ix_success_models_job_id"), "success_models", ["job_id"])
    op.create_table(
        "success_predictions",
        sa.Column("model_id", sa.Integer(), nullable=False),
        sa.Column("episode_id", sa.Integer(), nullable=False),
        sa.Column("p_success", sa.Float(), nullable=False),
        sa.Column("out_of_fold", sa.Boolean(), nullable=False),
        sa.ForeignKeyConstraint(["model_id"], ["success_models.id"],
                                name=op.f("fk_success_predictions_model_id_success_models"), ondelete="CASCADE"),
        sa.ForeignKeyConstraint(["episode_id"], ["episodes.id"],
                                name=op.f("fk_success_predictions_episode_id_episodes"), ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("model_id", "episode_id", name=op.f("pk_success_predictions")),
    )
    op.create_index(op.f("ix_success_predictions_episode_id"), "success_predictions", ["episode_id"])


def downgrade() -> None:
    op.drop_index(op.f("ix_success_predictions_episode_id"), table_name="success_predictions")
    op.drop_table("success_predictions")
    op.drop_index(op.f("ix_success_models_job_id"), table_name="success_models")
    op.drop_table("success_models")
    op.execute("UPDATE datasets SET label_source = 'majority' WHERE label_source = 'triaged'")
    _check("datasets", "label_source", LABEL_SOURCES)
    op.execute("DELETE FROM episode_flags WHERE name = 'model_vs_label'")
    _check("episode_flags", "name", FLAGS)
    op.execute("DELETE FROM jobs WHERE kind = 'success'")
    _check("jobs", "kind", KINDS)
