"""The collection's facets, kept relationally so a search page counts them in the database
(issue 21) instead of asking the triple store.

Each object has one `ObjectFacet` row per value it has in each facet of `FACETS`. A row
carries the level of the record field it comes from (a maker withheld from anonymous
visitors is a level-1 row), so a count never reveals what the record hides. The rows are
derived from the record on every flush (`_derive_facets`) and by the importer's bulk insert
(`facet_rows`); nothing writes them by hand.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable
from typing import Any, NamedTuple

from pydantic import ValidationError
from sqlalchemy import (
    ForeignKey,
    Index,
    Integer,
    SmallInteger,
    String,
    delete,
    event,
    insert,
)
from sqlalchemy.orm import Mapped, Session, mapped_column

from ontology.records import ObjectRecord, earliest_day, latest_day
from service.access.levels import LEVEL, PUBLIC, Visibility
from service.db import Base
from service.objects.models import HeritageObject

log = logging.getLogger(__name__)
MAX_VALUE = 200


class Facet(NamedTuple):
    """A facet: its name in URLs, its label on pages, the record field that holds it (which
    a record may withhold) and how to read its values from a record."""

    name: str
    label: str
    field: str
    values: Callable[[ObjectRecord], Iterable[str]]
    vocabulary: str | None = None  # the scheme whose labels name its values


def _century(year: int) -> str:
    start = (year // 100) * 100
    return f"{start}s"  # "1700s": sorts by text as by time for the years records hold


def _centuries(record: ObjectRecord) -> list[str]:
    span = _years(record)
    if span is None:
        return []
    first, last = span
    return [_century(y) for y in range((first // 100) * 100, last + 1, 100)]


def _years(record: ObjectRecord) -> tuple[int, int] | None:
    when = record.production_date
    if when is None or (when.begin is None and when.end is None):
        return None
    begin = earliest_day(when.begin or when.end or "").year
    end = latest_day(when.end or when.begin or "").year
    return begin, max(begin, end)


#: The facet whose rows carry the production date's years (the date-range filter's)
DATED = "century"
#: Every facet of the collection page, in the order the page shows them.
FACETS: tuple[Facet, ...] = (
    Facet("kind", "Kind", "kind", lambda r: [r.kind], "object-types"),
    Facet("style", "Style", "style", lambda r: [r.style] if r.style else [], "styles"),
    Facet("pattern", "Pattern", "patterns", lambda r: r.patterns, "patterns"),
    Facet("motif", "Motif", "motifs", lambda r: r.motifs, "motifs"),
    Facet("material", "Material", "materials", lambda r: r.materials, "materials"),
    Facet("maker", "Maker", "maker", lambda r: [r.maker.name] if r.maker else []),
    Facet(DATED, "Made in", "production_date", _centuries),
)
FACET_NAMES = tuple(f.name for f in FACETS)
BY_NAME = {f.name: f for f in FACETS}
#: Not in the record: the status of an object's scans (from the scans' rows).
STATUS = "status"


class ObjectFacet(Base):
    __tablename__ = "object_facets"

    object_id: Mapped[str] = mapped_column(
        ForeignKey("objects.id", ondelete="CASCADE"), primary_key=True
    )
    facet: Mapped[str] = mapped_column(String(16), primary_key=True)
    value: Mapped[str] = mapped_column(String(MAX_VALUE), primary_key=True)
    #: who may count it: the level of the record field it comes from
    level: Mapped[int] = mapped_column(SmallInteger, default=0)
    #: on a `century` row, the production date's years (for a date-range filter)
    year_begin: Mapped[int | None] = mapped_column(Integer)
    year_end: Mapped[int | None] = mapped_column(Integer)

    __table_args__ = (Index("ix_object_facets_facet_value", "facet", "value", "level"),)


def facet_rows(object_id: str, record: ObjectRecord) -> list[dict[str, Any]]:
    """The facet rows of one record (pure: what the table holds for it)."""
    years = _years(record)
    rows = []
    for facet in FACETS:
        withheld = record.field_visibility.get(facet.field)  # type: ignore[call-overload]
        level = LEVEL[Visibility(withheld)] if withheld else PUBLIC
        for value in sorted(set(facet.values(record))):
            row = {
                "object_id": object_id,
                "facet": facet.name,
                "value": value[:MAX_VALUE],
                "level": level,
                "year_begin": None,
                "year_end": None,
            }
            if facet.name == DATED and years is not None:
                row["year_begin"], row["year_end"] = years
            rows.append(row)
    return rows


def _rows_of(object_id: str, record: Any) -> list[dict[str, Any]]:
    try:
        checked = ObjectRecord.model_validate(record)
    except ValidationError:  # a row written past the service (a fixture, a repair): unfaceted
        log.warning("object %s has a record that does not validate: no facets", object_id)
        return []
    return facet_rows(object_id, checked)


@event.listens_for(Session, "after_flush")
def _derive_facets(session: Session, _context: Any) -> None:
    # after the flush: the objects' rows exist for the facets' foreign key (the unit of work
    # orders inserts by relationships, and there is none to these rows)
    changed = {
        obj.id: obj.record
        for obj in (*session.new, *session.dirty)
        if isinstance(obj, HeritageObject) and obj.id is not None
    }
    if not changed:
        return
    connection = session.connection()
    connection.execute(delete(ObjectFacet).where(ObjectFacet.object_id.in_(list(changed))))
    rows = [row for object_id, record in changed.items() for row in _rows_of(object_id, record)]
    if rows:
        connection.execute(insert(ObjectFacet), rows)
