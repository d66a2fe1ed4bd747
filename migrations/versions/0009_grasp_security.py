"""grasp security: mass properties, densities, grip forces and contact patches

Revision ID: 0009
Revises: 0008
Create Date: 2027-01-20 10:00:00.000000

- ``parts.mass``: the closed mesh's volume, centre of mass and inertia per unit density
  (``{"closed": false}`` for an open mesh; NULL: stored before gripdb computed them, filled
  in when the part is ingested again); ``parts.density`` (g/cm³) and ``parts.material``, as
  the last ingest gave them (NULL: the default material).
- ``grippers.grip_force`` (N) and ``grippers.friction``: NULL takes the defaults.
- ``grasps.patch_*``: each contact patch's centroid, polar second moment and mean distance
  to the closing axis, and ``twist_lever``; NULL for grasps stored before (``ingest
  --force`` computes them).

Only columns are added (no table is rebuilt): on SQLite each is one ``ALTER TABLE``.
"""
from typing import Sequence, Union

from alembic import op
import sqlalchemy as sa

revision: str = '0009'
down_revision: Union[str, None] = '0008'
branch_labels: Union[str, Sequence[str], None] = None
depends_on: Union[str, Sequence[str], None] = None

PATCH_COLUMNS = ('patch_cu_a', 'patch_cv_a', 'patch_j_a', 'patch_r_a',
                 'patch_cu_b', 'patch_cv_b', 'patch_j_b', 'patch_r_b', 'twist_lever')


def upgrade() -> None:
    with op.batch_alter_table('parts', schema=None) as batch_op:
        batch_op.add_column(sa.Column('mass', sa.JSON(none_as_null=True), nullable=True))
        batch_op.add_column(sa.Column('density', sa.Float(), nullable=True))
        batch_op.add_column(sa.Column('material', sa.String(length=32), nullable=True))
    with op.batch_alter_table('grippers', schema=None) as batch_op:
        batch_op.add_column(sa.Column('grip_force', sa.Float(), nullable=True))
        batch_op.add_column(sa.Column('friction', sa.Float(), nullable=True))
    with op.batch_alter_table('grasps', schema=None) as batch_op:
        for name in PATCH_COLUMNS:
            batch_op.add_column(sa.Column(name, sa.Float(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table('grasps', schema=None) as batch_op:
        for name in reversed(PATCH_COLUMNS):
            batch_op.drop_column(name)
    with op.batch_alter_table('grippers', schema=None) as batch_op:
        batch_op.drop_column('friction')
        batch_op.drop_column('grip_force')
    with op.batch_alter_table('parts', schema=None) as batch_op:
        batch_op.drop_column('material')
        batch_op.drop_column('density')
        batch_op.drop_column('mass')
