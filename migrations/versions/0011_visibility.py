"""visibility and rights: every gated row's derived access (level, end of embargo, owner);
a scan's and a result file's own setting; a scan's rights

Revision ID: 0011
Revises: 0010
Create Date: 2026-12-24 08:30:00
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

import service.db

revision = "0011"
down_revision = "0010"
branch_labels = None
depends_on = None

GATED = ("objects", "scans", "jobs", "job_files", "attribute_assignments")
OWN_SETTING = ("scans", "job_files")


def upgrade() -> None:
    # Plain ALTER TABLE ... ADD COLUMN: a batch copy of `scans` on SQLite would cascade.
    for table in GATED:
        op.add_column(
            table, sa.Column("access_level", sa.SmallInteger(), server_default="0", nullable=False)
        )
        op.add_column(
            table, sa.Column("public_from", service.db.UTCDateTime(timezone=True), nullable=True)
        )
        op.add_column(table, sa.Column("owner_key_id", sa.String(length=36), nullable=True))
    for table in OWN_SETTING:
        op.add_column(table, sa.Column("visibility", sa.String(length=16), nullable=True))
        op.add_column(
            table, sa.Column("embargo_until", service.db.UTCDateTime(timezone=True), nullable=True)
        )
    op.add_column("scans", sa.Column("rights", sa.JSON(), nullable=True))
    for table in GATED:  # the few rows not everyone may see (service.access.gate)
        op.create_index(
            f"ix_{table}_hidden",
            table,
            ["access_level", "public_from", "owner_key_id"],  # all that `hidden` reads
            sqlite_where=sa.text("access_level > 0"),
            postgresql_where=sa.text("access_level > 0"),
        )
    # Every record and scan so far was public (the default above). The jobs someone asked
    # for become theirs and the curators' (their owner is not known: curators only).
    owned = "('search', 'segmentation', 'enhancement', 'fabrication')"
    op.execute(f"UPDATE jobs SET access_level = 2 WHERE kind IN {owned}")
    op.execute(
        "UPDATE job_files SET access_level = 2 WHERE job_id IN "
        f"(SELECT id FROM jobs WHERE kind IN {owned})"
    )


def downgrade() -> None:
    # Plain ALTER TABLE ... DROP COLUMN (SQLite 3.35+): a batch copy would drop and recreate
    # `scans`, and SQLite would cascade that drop into every table referring to it.
    for table in GATED:
        op.drop_index(f"ix_{table}_hidden", table_name=table)
    op.drop_column("scans", "rights")
    for table in OWN_SETTING:
        op.drop_column(table, "embargo_until")
        op.drop_column(table, "visibility")
    for table in GATED:
        op.drop_column(table, "owner_key_id")
        op.drop_column(table, "public_from")
        op.drop_column(table, "access_level")
