"""the contact tolerance of a run

Revision ID: 0006
Revises: 0005
Create Date: 2027-01-08 10:00:00.000000

``runs.contact_tol`` keeps the tolerance (mm) a run's overlaps were judged with: an
overlap within ``100 × tol × perimeter / area`` of the jaw of a threshold reaches it.  Runs
stored before keep NULL: they were judged with the fixed 1e-6 percentage points, and are
still read that way (their suitable counts were counted so).
"""
from typing import Sequence, Union

from alembic import op
import sqlalchemy as sa

revision: str = '0006'
down_revision: Union[str, None] = '0005'
branch_labels: Union[str, Sequence[str], None] = None
depends_on: Union[str, Sequence[str], None] = None


def upgrade() -> None:
    with op.batch_alter_table('runs', schema=None) as batch_op:
        batch_op.add_column(sa.Column('contact_tol', sa.Float(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table('runs', schema=None) as batch_op:
        batch_op.drop_column('contact_tol')
