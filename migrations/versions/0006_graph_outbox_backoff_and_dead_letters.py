"""graph outbox: backoff (next_attempt_at) and dead letters (dead_at)

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-20 07:00:00
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

import service.db

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("graph_outbox", schema=None) as batch_op:
        batch_op.add_column(
            sa.Column("next_attempt_at", service.db.UTCDateTime(timezone=True), nullable=True)
        )
        batch_op.add_column(
            sa.Column("dead_at", service.db.UTCDateTime(timezone=True), nullable=True)
        )
        batch_op.create_index(batch_op.f("ix_graph_outbox_dead_at"), ["dead_at"], unique=False)


def downgrade() -> None:
    with op.batch_alter_table("graph_outbox", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_graph_outbox_dead_at"))
        batch_op.drop_column("dead_at")
        batch_op.drop_column("next_attempt_at")
