"""grasps: one index in a query's best-first order

Revision ID: 0008
Revises: 0007
Create Date: 2026-12-16 17:55:00.000000

A query reads a run's grasps best first: the lower overlap descending, then pair and row.
The index (run_id, min_overlap DESC, pair_idx, id) gives that order as it is, so ORDER BY
... LIMIT reads only the rows it returns; it replaces (run_id, min_overlap), whose uses
(the threshold's range, a run's rows) it serves too.
"""
from typing import Sequence, Union

import sqlalchemy as sa
from alembic import op


revision: str = '0008'
down_revision: Union[str, None] = '0007'
branch_labels: Union[str, Sequence[str], None] = None
depends_on: Union[str, Sequence[str], None] = None


def upgrade() -> None:
    with op.batch_alter_table('grasps', schema=None) as batch_op:
        batch_op.drop_index('ix_grasps_run_min_overlap')
        batch_op.create_index('ix_grasps_run_best', ['run_id', sa.text('min_overlap DESC'), 'pair_idx', 'id'],
                              unique=False)


def downgrade() -> None:
    with op.batch_alter_table('grasps', schema=None) as batch_op:
        batch_op.drop_index('ix_grasps_run_best')
        batch_op.create_index('ix_grasps_run_min_overlap', ['run_id', 'min_overlap'], unique=False)
