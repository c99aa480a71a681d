"""object_facets: each object's values per facet of the collection page, with the level of
the record field they come from (service.objects.facets)

Revision ID: 0012
Revises: 0011
Create Date: 2026-12-24 14:00:00
"""

from __future__ import annotations

import json

import sqlalchemy as sa
from alembic import op

revision = "0012"
down_revision = "0011"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "object_facets",
        sa.Column("object_id", sa.String(length=36), nullable=False),
        sa.Column("facet", sa.String(length=16), nullable=False),
        sa.Column("value", sa.String(length=200), nullable=False),
        sa.Column("level", sa.SmallInteger(), nullable=False),
        sa.Column("year_begin", sa.Integer(), nullable=True),
        sa.Column("year_end", sa.Integer(), nullable=True),
        sa.ForeignKeyConstraint(["object_id"], ["objects.id"], ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("object_id", "facet", "value"),
    )
    op.create_index("ix_object_facets_facet_value", "object_facets", ["facet", "value", "level"])
    # The records so far: their rows as the code of this revision derives them.
    from ontology.records import ObjectRecord
    from service.objects.facets import facet_rows

    bind = op.get_bind()
    table = sa.table(
        "object_facets",
        *(sa.column(c) for c in ("object_id", "facet", "value", "level", "year_begin", "year_end")),
    )
    result = bind.execute(sa.text("SELECT id, record FROM objects"))
    while batch := result.fetchmany(1000):
        rows = []
        for object_id, record in batch:
            data = json.loads(record) if isinstance(record, str) else record
            rows += facet_rows(object_id, ObjectRecord.model_validate(data))
        if rows:
            bind.execute(table.insert(), rows)


def downgrade() -> None:
    op.drop_index("ix_object_facets_facet_value", table_name="object_facets")
    op.drop_table("object_facets")
