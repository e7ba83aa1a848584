"""who simulates a study

A study is simulated by the service's dem_core or by the user's own code (external); its
designs inherit that. Existing studies with an external design become external, the
others dem_core.

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-16 16:10:00
"""

import sqlalchemy as sa
from alembic import op

revision = "0005"
down_revision = "0004"
branch_labels = None
depends_on = None


def upgrade() -> None:
    """Apply this revision."""
    with op.batch_alter_table("studies", schema=None) as batch_op:
        batch_op.add_column(sa.Column("simulator", sa.String(length=20),
                                      server_default="dem_core", nullable=False))
    op.execute(sa.text("UPDATE studies SET simulator = 'external' WHERE id IN "
                       "(SELECT study_id FROM designs WHERE external)"))


def downgrade() -> None:
    """Revert this revision."""
    with op.batch_alter_table("studies", schema=None) as batch_op:
        batch_op.drop_column("simulator")
