"""attribute_assignments: the evidence of a guess (the vote, the neighbours' distances, the
method's version; JSON, NULL on guesses made before)

Revision ID: 0009
Revises: 0008
Create Date: 2026-12-24 04:15:00
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0009"
down_revision = "0008"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("attribute_assignments", sa.Column("evidence", sa.JSON(), nullable=True))


def downgrade() -> None:
    op.drop_column("attribute_assignments", "evidence")
