"""grasps: an index in a run's security order

Revision ID: 0010
Revises: 0009
Create Date: 2026-12-22 03:00:00.000000

A query ordered by security over one run reads its grasps by twist lever, descending
(``k·min(2, L)`` then ``k·L`` is the order of ``L``: gripdb.grasp_sql.order_by). The index
(run_id, twist_lever), walked backwards, gives that order as it is (NULL last, as SQLite
sorts a descending NULL), so ORDER BY ... LIMIT reads only the rows it returns instead of
sorting all of the run's rows above the threshold. One CREATE INDEX: no table is rebuilt.
"""
from typing import Sequence, Union

from alembic import op


revision: str = '0010'
down_revision: Union[str, None] = '0009'
branch_labels: Union[str, Sequence[str], None] = None
depends_on: Union[str, Sequence[str], None] = None


def upgrade() -> None:
    op.create_index('ix_grasps_run_lever', 'grasps', ['run_id', 'twist_lever'], unique=False)


def downgrade() -> None:
    op.drop_index('ix_grasps_run_lever', table_name='grasps')
