"""gripper bodies, collisions and resting poses

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-16 15:10:00.000000

A gripper may carry a body (``grippers.body``); ``grippers.pads_hash`` identifies its pads
and openings alone, so grippers with the same pads share overlaps.  Every grasp of a
bodied gripper records whether the body meets the part (``grasps.collision``: 0 free, else
the volumes' bits).  ``poses`` keeps each analysed part's resting poses.
"""
from typing import Sequence, Union

from alembic import op
import sqlalchemy as sa

revision: str = '0004'
down_revision: Union[str, None] = '0003'
branch_labels: Union[str, Sequence[str], None] = None
depends_on: Union[str, Sequence[str], None] = None


def upgrade() -> None:
    with op.batch_alter_table('grippers', schema=None) as batch_op:
        batch_op.add_column(sa.Column('body', sa.JSON(none_as_null=True), nullable=True))
        batch_op.add_column(sa.Column('pads_hash', sa.String(length=64), nullable=True))
        batch_op.create_index(batch_op.f('ix_grippers_pads_hash'), ['pads_hash'], unique=False)
    # every gripper stored so far has no body: its pads hash is its definition hash
    op.execute("UPDATE grippers SET pads_hash = definition_hash")
    with op.batch_alter_table('grasps', schema=None) as batch_op:
        batch_op.add_column(sa.Column('collision', sa.Integer(), nullable=True))
    op.create_table(
        'poses',
        sa.Column('id', sa.Integer(), nullable=False),
        sa.Column('analysis_id', sa.Integer(), nullable=False),
        sa.Column('idx', sa.Integer(), nullable=False),
        sa.Column('probability', sa.Float(), nullable=False),
        sa.Column('transform', sa.JSON(), nullable=False),
        sa.Column('com_source', sa.String(length=16), nullable=False),
        sa.ForeignKeyConstraint(['analysis_id'], ['analyses.id'], name=op.f('fk_poses_analysis_id_analyses'),
                                ondelete='CASCADE'),
        sa.PrimaryKeyConstraint('id', name=op.f('pk_poses')),
        sa.UniqueConstraint('analysis_id', 'idx', name=op.f('uq_poses_analysis_id')),
    )


def downgrade() -> None:
    op.drop_table('poses')
    with op.batch_alter_table('grasps', schema=None) as batch_op:
        batch_op.drop_column('collision')
    with op.batch_alter_table('grippers', schema=None) as batch_op:
        batch_op.drop_index(batch_op.f('ix_grippers_pads_hash'))
        batch_op.drop_column('pads_hash')
        batch_op.drop_column('body')
