"""surfaces keep the B-rep faces they came from

Revision ID: 0007
Revises: 0006
Create Date: 2026-12-16 17:20:00.000000

A part read from STEP keeps, for each gripping surface, the numbers of the B-rep faces
it is made of (``surfaces.brep_faces``, a JSON list); NULL for a part read from a mesh.
"""
from typing import Sequence, Union

from alembic import op
import sqlalchemy as sa

revision: str = '0007'
down_revision: Union[str, None] = '0006'
branch_labels: Union[str, Sequence[str], None] = None
depends_on: Union[str, Sequence[str], None] = None


def upgrade() -> None:
    with op.batch_alter_table('surfaces', schema=None) as batch_op:
        batch_op.add_column(sa.Column('brep_faces', sa.JSON(none_as_null=True), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table('surfaces', schema=None) as batch_op:
        batch_op.drop_column('brep_faces')
