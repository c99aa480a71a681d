"""The collection page's search: the facet rows (`service.objects.facets`) read into an
in-memory `FacetIndex` once per change of the collection, then every search counted there.

The index is rebuilt when the collection's signature changes: how many objects and scans
there are, their latest update and the sum of their access levels (one aggregate query per
page, tens of ms at 100,000 objects on SQLite). A rebuild reads every facet row (1.6 to 3 s
at 100,000 objects on SQLite; docs/web.md), under a lock, so concurrent pages wait for one
rebuild.
The page's objects are then read through the viewer's session, so the gate
(`service.access.gate`) still has the last word on what is shown.
"""

from __future__ import annotations

import threading
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from sqlalchemy import Engine, func, select
from sqlalchemy.orm import Session

from service.access.gate import viewer_of
from service.access.levels import PRIVATE
from service.db import utcnow
from service.objects.facet_index import (
    AccessColumns,
    FacetColumns,
    FacetIndex,
    ObjectColumns,
    Search,
    StatusColumns,
)
from service.objects.facets import DATED, FACET_NAMES, STATUS, ObjectFacet
from service.objects.models import HeritageObject, ObjectScan
from service.scans.models import Scan

OBJECTS = HeritageObject.__table__.c
SCANS = Scan.__table__.c
FACET_ROWS = ObjectFacet.__table__.c
LINKS = ObjectScan.__table__.c


@dataclass
class CollectionPage:
    objects: Sequence[HeritageObject]
    total: int
    counts: dict[str, list[tuple[str, int]]]


def _signature(session: Session) -> tuple[Any, ...]:
    def of(columns: Any) -> tuple[Any, ...]:
        row = session.execute(
            select(func.count(), func.max(columns.updated_at), func.sum(columns.access_level))
        ).one()
        return tuple(row)

    return (*of(OBJECTS), *of(SCANS))


def _access(rows: Sequence[Any], level: int, public_from: int, owner: int) -> AccessColumns:
    return AccessColumns(
        np.fromiter((r[level] or 0 for r in rows), dtype=np.int8, count=len(rows)),
        np.fromiter(
            (np.inf if r[public_from] is None else r[public_from].timestamp() for r in rows),
            dtype=float,
            count=len(rows),
        ),
        [r[owner] for r in rows],
    )


def build_index(session: Session) -> FacetIndex:
    """Every object's facet rows, access and scans' statuses, read with Core selects (no
    viewer's criteria: the index holds everything, and each search filters by viewer)."""
    objects = session.execute(
        select(
            OBJECTS.id, OBJECTS.title, OBJECTS.accession_id, OBJECTS.access_level,
            OBJECTS.public_from, OBJECTS.owner_key_id,
        ).order_by(OBJECTS.created_at.desc(), OBJECTS.id)
    ).all()  # fmt: skip
    position = {row[0]: i for i, row in enumerate(objects)}
    # the driver's own cursor: SQLAlchemy's rows tripled the time of reading 650,000
    cursor = session.connection().connection.driver_connection.cursor()  # type: ignore[union-attr]
    try:
        cursor.execute(
            "SELECT object_id, facet, value, level, year_begin, year_end FROM object_facets"
        )
        raw = cursor.fetchall()
    finally:
        cursor.close()
    facet_rows = [
        row
        for row in raw
        if row[0] in position  # (an object created since the first read)
    ]  # fmt: skip
    statuses = [
        row
        for row in session.execute(
            select(
                LINKS.object_id, SCANS.status, SCANS.access_level, SCANS.public_from,
                SCANS.owner_key_id,
            ).join_from(ObjectScan.__table__, Scan.__table__, SCANS.id == LINKS.scan_id)
        ).all()
        if row[0] in position
    ]  # fmt: skip
    count = len(facet_rows)

    def years(at: int) -> np.ndarray:
        return np.fromiter(
            (np.nan if r[at] is None else r[at] for r in facet_rows), dtype=float, count=count
        )

    return FacetIndex(
        ObjectColumns(
            [r[0] for r in objects],
            [f"{r[1]} {r[2]}" for r in objects],
            _access(objects, 3, 4, 5),
        ),
        FacetColumns(
            np.fromiter((position[r[0]] for r in facet_rows), dtype=np.int64, count=count),
            [r[1] for r in facet_rows],
            [r[2] for r in facet_rows],
            np.fromiter((r[3] for r in facet_rows), dtype=np.int8, count=count),
            years(4),
            years(5),
        ),
        StatusColumns(
            np.fromiter((position[r[0]] for r in statuses), dtype=np.int64, count=len(statuses)),
            [r[1] for r in statuses],
            _access(statuses, 2, 3, 4),
        ),
        status_facet=STATUS,
        dated_facet=DATED,
    )


class _Cached:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.signature: tuple[Any, ...] | None = None
        self.index: FacetIndex | None = None


#: One index per engine, gone with it (an id could be reused by the next engine)
_CACHES: weakref.WeakKeyDictionary[Engine, _Cached] = weakref.WeakKeyDictionary()
_CACHES_LOCK = threading.Lock()


def current_index(session: Session) -> FacetIndex:
    """The index of the collection as it is now, rebuilt only when it has changed."""
    engine = session.get_bind().engine  # (a Connection's engine, or the engine itself)
    with _CACHES_LOCK:
        cached = _CACHES.setdefault(engine, _Cached())
    signature = _signature(session)
    with cached.lock:
        if cached.index is None or cached.signature != signature:
            cached.index, cached.signature = build_index(session), signature
        return cached.index


class FacetSearch:
    def __init__(self, session: Session) -> None:
        self.session = session

    def page(self, query: Search) -> CollectionPage:
        viewer = viewer_of(self.session)
        level = PRIVATE if viewer is None else viewer.level
        key_id = None if viewer is None else viewer.key_id
        found = current_index(self.session).search(
            query, level=level, key_id=key_id, now=utcnow().timestamp(), facets=FACET_NAMES
        )
        rows = self.session.scalars(
            select(HeritageObject).where(HeritageObject.id.in_(found.ids))
        ).all()  # through the gate
        by_id = {obj.id: obj for obj in rows}
        return CollectionPage(
            [by_id[i] for i in found.ids if i in by_id], found.total, found.counts
        )
