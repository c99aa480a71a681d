"""attribute assignments

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-13 09:43:13.787362
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

import service.db  # noqa: F401  (custom column types)

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "attribute_assignments",
        sa.Column("id", sa.String(length=36), nullable=False),
        sa.Column("object_id", sa.String(length=36), nullable=True),
        sa.Column("scan_id", sa.String(length=36), nullable=True),
        sa.Column("facet", sa.String(length=16), nullable=False),
        sa.Column("term", sa.String(length=64), nullable=False),
        sa.Column("confidence", sa.Double(), nullable=False),
        sa.Column("method", sa.String(length=64), nullable=False),
        sa.Column("neighbours", sa.JSON(), nullable=False),
        sa.Column("status", sa.String(length=16), nullable=False),
        sa.Column("created_at", service.db.UTCDateTime(timezone=True), nullable=False),
        sa.Column("reviewed_at", service.db.UTCDateTime(timezone=True), nullable=True),
        sa.Column("reviewed_by", sa.String(length=36), nullable=True),
        sa.ForeignKeyConstraint(
            ["object_id"],
            ["objects.id"],
            name=op.f("fk_attribute_assignments_object_id_objects"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["scan_id"],
            ["scans.id"],
            name=op.f("fk_attribute_assignments_scan_id_scans"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_attribute_assignments")),
    )
    with op.batch_alter_table("attribute_assignments", schema=None) as batch_op:
        batch_op.create_index(
            batch_op.f("ix_attribute_assignments_object_id"), ["object_id"], unique=False
        )
        batch_op.create_index(
            batch_op.f("ix_attribute_assignments_scan_id"), ["scan_id"], unique=False
        )
        batch_op.create_index(
            batch_op.f("ix_attribute_assignments_status"), ["status"], unique=False
        )


def downgrade() -> None:
    with op.batch_alter_table("attribute_assignments", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_attribute_assignments_status"))
        batch_op.drop_index(batch_op.f("ix_attribute_assignments_scan_id"))
        batch_op.drop_index(batch_op.f("ix_attribute_assignments_object_id"))

    op.drop_table("attribute_assignments")
