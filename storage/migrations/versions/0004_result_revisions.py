"""result versions and their history

A result of an external run may be replaced or withdrawn; the version it replaces is kept
in ``result_revisions`` with who changed it, when and why.

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-16 16:00:00
"""

import sqlalchemy as sa
from alembic import op

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None


def upgrade() -> None:
    """Apply this revision."""
    with op.batch_alter_table("results", schema=None) as batch_op:
        batch_op.add_column(sa.Column("version", sa.Integer(), server_default="1",
                                      nullable=False))
    op.create_table(
        "result_revisions",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("run_id", sa.Integer(), nullable=False),
        sa.Column("version", sa.Integer(), nullable=False),
        sa.Column("responses", sa.JSON(), nullable=False),
        sa.Column("curve", sa.JSON(), nullable=False),
        sa.Column("engine_version", sa.String(length=80), nullable=False),
        sa.Column("source", sa.String(length=20), nullable=False),
        sa.Column("stored_unix_s", sa.Float(), nullable=False),
        sa.Column("change", sa.String(length=12), nullable=False),
        sa.Column("changed_by", sa.String(length=200), nullable=False),
        sa.Column("reason", sa.Text(), nullable=True),
        sa.Column("changed_unix_s", sa.Float(), nullable=False),
        sa.CheckConstraint("change IN ('replaced', 'withdrawn')", name="result_change"),
        sa.ForeignKeyConstraint(["run_id"], ["runs.id"], ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("id"),
        sa.UniqueConstraint("run_id", "version"),
    )
    with op.batch_alter_table("result_revisions", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_result_revisions_run_id"), ["run_id"],
                              unique=False)


def downgrade() -> None:
    """Revert this revision."""
    with op.batch_alter_table("result_revisions", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_result_revisions_run_id"))
    op.drop_table("result_revisions")
    with op.batch_alter_table("results", schema=None) as batch_op:
        batch_op.drop_column("version")
