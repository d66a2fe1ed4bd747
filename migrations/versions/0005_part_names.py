"""part names point at one current part version

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-16 17:10:00.000000

A part version is its content (hash + units); ``part_names`` maps each name to the one
version that answers for it.  Existing databases: each name points at its newest version
(the one whose runs answered before).
"""
from typing import Sequence, Union

from alembic import op
import sqlalchemy as sa

revision: str = '0005'
down_revision: Union[str, None] = '0004'
branch_labels: Union[str, Sequence[str], None] = None
depends_on: Union[str, Sequence[str], None] = None


def upgrade() -> None:
    op.create_table(
        'part_names',
        sa.Column('name', sa.String(length=255), nullable=False),
        sa.Column('part_id', sa.Integer(), nullable=False),
        sa.Column('updated_at', sa.DateTime(), nullable=False),
        sa.ForeignKeyConstraint(['part_id'], ['parts.id'], name=op.f('fk_part_names_part_id_parts'),
                                ondelete='CASCADE'),
        sa.PrimaryKeyConstraint('name', name=op.f('pk_part_names')),
    )
    with op.batch_alter_table('part_names', schema=None) as batch_op:
        batch_op.create_index(batch_op.f('ix_part_names_part_id'), ['part_id'], unique=False)
    op.execute(
        "INSERT INTO part_names (name, part_id, updated_at) "
        "SELECT name, MAX(id), CURRENT_TIMESTAMP FROM parts GROUP BY name"
    )


def downgrade() -> None:
    with op.batch_alter_table('part_names', schema=None) as batch_op:
        batch_op.drop_index(batch_op.f('ix_part_names_part_id'))
    op.drop_table('part_names')
