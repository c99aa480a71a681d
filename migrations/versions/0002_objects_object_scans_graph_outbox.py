"""objects, object scans, graph outbox

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-13 08:43:10.847227
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

import service.db  # noqa: F401  (custom column types)

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "graph_outbox",
        sa.Column("id", sa.Integer(), autoincrement=True, nullable=False),
        sa.Column("subject_kind", sa.String(length=16), nullable=False),
        sa.Column("subject_id", sa.String(length=36), nullable=False),
        sa.Column("attempts", sa.Integer(), nullable=False),
        sa.Column("last_error", sa.String(), nullable=True),
        sa.Column("created_at", service.db.UTCDateTime(timezone=True), nullable=False),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_graph_outbox")),
    )
    with op.batch_alter_table("graph_outbox", schema=None) as batch_op:
        batch_op.create_index(
            batch_op.f("ix_graph_outbox_subject_id"), ["subject_id"], unique=False
        )

    op.create_table(
        "objects",
        sa.Column("id", sa.String(length=36), nullable=False),
        sa.Column("kind", sa.String(length=32), nullable=False),
        sa.Column("title", sa.String(length=500), nullable=False),
        sa.Column("accession_id", sa.String(length=200), nullable=False),
        sa.Column("made_from_id", sa.String(length=36), nullable=True),
        sa.Column("record", sa.JSON(), nullable=False),
        sa.Column("version", sa.Integer(), nullable=False),
        sa.Column("created_at", service.db.UTCDateTime(timezone=True), nullable=False),
        sa.Column("updated_at", service.db.UTCDateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["made_from_id"],
            ["objects.id"],
            name=op.f("fk_objects_made_from_id_objects"),
            ondelete="RESTRICT",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_objects")),
        sa.UniqueConstraint("accession_id", name=op.f("uq_objects_accession_id")),
    )
    with op.batch_alter_table("objects", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_objects_created_at"), ["created_at"], unique=False)
        batch_op.create_index(batch_op.f("ix_objects_kind"), ["kind"], unique=False)
        batch_op.create_index(batch_op.f("ix_objects_made_from_id"), ["made_from_id"], unique=False)

    op.create_table(
        "object_scans",
        sa.Column("object_id", sa.String(length=36), nullable=False),
        sa.Column("scan_id", sa.String(length=36), nullable=False),
        sa.ForeignKeyConstraint(
            ["object_id"],
            ["objects.id"],
            name=op.f("fk_object_scans_object_id_objects"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["scan_id"],
            ["scans.id"],
            name=op.f("fk_object_scans_scan_id_scans"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("object_id", "scan_id", name=op.f("pk_object_scans")),
    )
    with op.batch_alter_table("object_scans", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_object_scans_scan_id"), ["scan_id"], unique=False)


def downgrade() -> None:
    with op.batch_alter_table("object_scans", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_object_scans_scan_id"))

    op.drop_table("object_scans")
    with op.batch_alter_table("objects", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_objects_made_from_id"))
        batch_op.drop_index(batch_op.f("ix_objects_kind"))
        batch_op.drop_index(batch_op.f("ix_objects_created_at"))

    op.drop_table("objects")
    with op.batch_alter_table("graph_outbox", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_graph_outbox_subject_id"))

    op.drop_table("graph_outbox")
