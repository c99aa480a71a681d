"""scans: the curator's up axis (``+x`` .. ``-z``; NULL = from the file or estimated)

Revision ID: 0008
Revises: 0007
Create Date: 2026-12-24 00:30:00
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0008"
down_revision = "0007"
branch_labels = None
depends_on = None


# Plain ALTER TABLE, not a batch copy: on SQLite a batch migration drops and recreates
# `scans`, and with foreign keys on, dropping it cascades to every job and feature row.
def upgrade() -> None:
    op.add_column("scans", sa.Column("up_axis", sa.String(length=2), nullable=True))


def downgrade() -> None:
    op.drop_column("scans", "up_axis")
