"""run seeds are 64-bit

Run seeds are drawn from 32-bit unsigned states (up to 2**32 - 1), beyond PostgreSQL's
INTEGER; SQLite stored them anyway.

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-13 13:10:00
"""

import sqlalchemy as sa
from alembic import op

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None


def upgrade() -> None:
    """Apply this revision."""
    with op.batch_alter_table("runs", schema=None) as batch_op:
        batch_op.alter_column("seed", existing_type=sa.Integer(), type_=sa.BigInteger(),
                              existing_nullable=False)


def downgrade() -> None:
    """Revert this revision."""
    with op.batch_alter_table("runs", schema=None) as batch_op:
        batch_op.alter_column("seed", existing_type=sa.BigInteger(), type_=sa.Integer(),
                              existing_nullable=False)
