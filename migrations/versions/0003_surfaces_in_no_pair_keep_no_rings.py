"""surfaces in no pair keep no rings

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-13 20:39:14.160935

Analysis contours only the surfaces that are in a candidate pair (a curved part's
thousands of unpaired facets cannot hold a grasp), so ``surfaces.rings`` may be NULL.
"""
from typing import Sequence, Union

from alembic import op
import sqlalchemy as sa

revision: str = '0003'
down_revision: Union[str, None] = '0002'
branch_labels: Union[str, Sequence[str], None] = None
depends_on: Union[str, Sequence[str], None] = None


def upgrade() -> None:
    with op.batch_alter_table('surfaces', schema=None) as batch_op:
        batch_op.alter_column('rings', existing_type=sa.JSON(), nullable=True)


def downgrade() -> None:
    # older code reads every surface's rings: an uncontoured surface becomes "no rings"
    op.execute("UPDATE surfaces SET rings = '[]' WHERE rings IS NULL")
    with op.batch_alter_table('surfaces', schema=None) as batch_op:
        batch_op.alter_column('rings', existing_type=sa.JSON(), nullable=False)
