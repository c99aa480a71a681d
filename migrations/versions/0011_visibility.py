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
    for table in GATED:
        with op.batch_alter_table(table) as batch:
            batch.add_column(
                sa.Column("access_level", sa.SmallInteger(), server_default="0", nullable=False)
            )
            batch.add_column(
                sa.Column("public_from", service.db.UTCDateTime(timezone=True), nullable=True)
            )
            batch.add_column(sa.Column("owner_key_id", sa.String(length=36), nullable=True))
    for table in OWN_SETTING:
        with op.batch_alter_table(table) as batch:
            batch.add_column(sa.Column("visibility", sa.String(length=16), nullable=True))
            batch.add_column(
                sa.Column("embargo_until", service.db.UTCDateTime(timezone=True), nullable=True)
            )
    with op.batch_alter_table("scans") as batch:
        batch.add_column(sa.Column("rights", sa.JSON(), nullable=True))
    # Every record and scan so far was public (the default above). The jobs someone asked
    # for become theirs and the curators' (their owner is not known: curators only).
    owned = "('search', 'segmentation', 'enhancement', 'fabrication')"
    op.execute(f"UPDATE jobs SET access_level = 2 WHERE kind IN {owned}")
    op.execute(
        "UPDATE job_files SET access_level = 2 WHERE job_id IN "
        f"(SELECT id FROM jobs WHERE kind IN {owned})"
    )


def downgrade() -> None:
    with op.batch_alter_table("scans") as batch:
        batch.drop_column("rights")
    for table in OWN_SETTING:
        with op.batch_alter_table(table) as batch:
            batch.drop_column("embargo_until")
            batch.drop_column("visibility")
    for table in GATED:
        with op.batch_alter_table(table) as batch:
            batch.drop_column("owner_key_id")
            batch.drop_column("public_from")
            batch.drop_column("access_level")
