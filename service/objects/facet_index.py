"""The collection page's facets counted in memory: numpy over the facet rows. Pure: arrays
in, ids and counts out; no database (`service.objects.search` loads it).

Why not count in SQL: a search that chooses values in two facets needs, per chosen facet,
the counts over what the *other* choices keep. On SQLite at 100,000 objects (650,000 facet
rows) those set operations took 0.5-1.7 s a page, tuned (docs/web.md); here every count
is one vectorised pass over a facet's rows, a few milliseconds.

Objects are kept newest first, so a page of results is a slice of the kept positions. Each
facet row keeps the level of the record field it comes from; each object its own access
(level, embargo end, owner) and each scan status row its scan's, so a count never includes
what its viewer may not see.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "AccessColumns",
    "FacetColumns",
    "FacetIndex",
    "Found",
    "ObjectColumns",
    "Search",
    "StatusColumns",
]

NO_OWNER = ""


@dataclass
class AccessColumns:
    """Who may see each row: ``level`` 0 anyone, 1 any key, 2 curators; ``public_from``
    (epoch seconds, inf without an embargo) the end of an embargo; ``owner`` the key that
    asked for it (None: nobody's)."""

    level: np.ndarray  # int
    public_from: np.ndarray  # float
    owner: Sequence[str | None]


@dataclass
class ObjectColumns:
    ids: Sequence[str]  # newest first
    texts: Sequence[str]  # what the words search: title and accession number
    access: AccessColumns


@dataclass
class FacetColumns:
    position: np.ndarray  # int: the object's index in the newest-first list
    facet: Sequence[str]
    value: Sequence[str]
    level: np.ndarray  # int: of the record field the value comes from
    year_begin: np.ndarray  # float (nan: not a dated row)
    year_end: np.ndarray


@dataclass
class StatusColumns:
    position: np.ndarray
    status: Sequence[str]
    access: AccessColumns  # the scans'


@dataclass(frozen=True)
class Search:
    chosen: Mapping[str, frozenset[str]] = field(default_factory=dict)
    year_from: int | None = None
    year_to: int | None = None
    text: str | None = None
    limit: int = 24
    offset: int = 0


@dataclass
class Found:
    ids: list[str]  # the page, newest first
    total: int
    counts: dict[str, list[tuple[str, int]]]  # facet -> (value, objects), most first


class _Access:
    def __init__(self, columns: AccessColumns) -> None:
        self.level = np.asarray(columns.level, dtype=np.int8)
        self.public_from = np.asarray(columns.public_from, dtype=float)
        owners = sorted({o for o in columns.owner if o})
        self.owner_codes = {owner: code for code, owner in enumerate(owners, start=1)}
        self.owner = np.fromiter(
            (self.owner_codes.get(o or NO_OWNER, 0) for o in columns.owner),
            dtype=np.int64,
            count=len(columns.owner),
        )

    def visible(self, level: int, key_id: str | None, now: float) -> np.ndarray:
        seen = (self.level <= level) | (self.public_from <= now)
        code = self.owner_codes.get(key_id or NO_OWNER)
        return seen | (self.owner == code) if code else seen


class _Facet:
    def __init__(self, position: np.ndarray, value: np.ndarray, level: np.ndarray) -> None:
        self.codes: dict[str, int] = {}  # dict lookups: faster than sorting the strings
        codes = np.fromiter(
            (self.codes.setdefault(v, len(self.codes)) for v in value), np.int64, len(value)
        )
        self.values = list(self.codes)
        self.position = position.astype(np.int64)
        self.value = codes.astype(np.int64).reshape(-1)
        self.level = level.astype(np.int8)

    def having(self, values: Iterable[str], level: int, size: int) -> np.ndarray:
        wanted = [self.codes[v] for v in values if v in self.codes]
        rows = np.isin(self.value, wanted) & (self.level <= level)
        kept = np.zeros(size, dtype=bool)
        kept[self.position[rows]] = True
        return kept

    def counts(self, kept: np.ndarray, level: int) -> list[tuple[str, int]]:
        rows = (self.level <= level) & kept[self.position]
        counted = np.bincount(self.value[rows], minlength=len(self.values))
        return [(self.values[i], int(n)) for i, n in enumerate(counted) if n]


class FacetIndex:
    """Objects (newest first), their facet rows and their scans' statuses."""

    def __init__(
        self,
        objects: ObjectColumns,
        rows: FacetColumns,
        statuses: StatusColumns,
        *,
        status_facet: str = "status",
        dated_facet: str = "century",
    ) -> None:
        self.ids = list(objects.ids)
        self.size = len(self.ids)
        self.texts = [t.lower() for t in objects.texts]
        self.access = _Access(objects.access)
        facet = np.asarray(rows.facet, dtype=object)
        value = np.asarray(rows.value, dtype=object)
        position = np.asarray(rows.position, dtype=np.int64)
        level = np.asarray(rows.level, dtype=np.int8)
        self.facets = {}
        for name in sorted(set(rows.facet)):
            mine = facet == name  # (object arrays compare element by element: 7 passes)
            self.facets[str(name)] = _Facet(position[mine], value[mine], level[mine])
        # a dated object's span, and the least level that may see it (127: undated)
        dated = (facet == dated_facet) & ~np.isnan(np.asarray(rows.year_begin, dtype=float))
        self.year_begin = np.full(self.size, np.inf)
        self.year_end = np.full(self.size, -np.inf)
        self.year_level = np.full(self.size, 127, dtype=np.int8)
        np.minimum.at(self.year_begin, position[dated], np.asarray(rows.year_begin)[dated])
        np.maximum.at(self.year_end, position[dated], np.asarray(rows.year_end)[dated])
        np.minimum.at(self.year_level, position[dated], level[dated])
        self.status_facet = status_facet
        status_values, status_codes = np.unique(
            np.asarray(statuses.status, dtype=object), return_inverse=True
        )
        self.status_values = [str(v) for v in status_values]
        self.status_position = np.asarray(statuses.position, dtype=np.int64)
        self.status_code = status_codes.astype(np.int64).reshape(-1)
        self.status_access = _Access(statuses.access)

    # --- what a search keeps ----------------------------------------------------------

    def _status_having(self, values: Iterable[str], seen_scans: np.ndarray) -> np.ndarray:
        wanted = [self.status_values.index(v) for v in values if v in self.status_values]
        rows = np.isin(self.status_code, wanted) & seen_scans
        kept = np.zeros(self.size, dtype=bool)
        kept[self.status_position[rows]] = True
        return kept

    def _kept(
        self, search: Search, level: int, seen_scans: np.ndarray, *, skip: str | None = None
    ) -> np.ndarray:
        kept = np.ones(self.size, dtype=bool)
        for facet, values in search.chosen.items():
            if facet == skip or not values:
                continue
            if facet == self.status_facet:
                kept &= self._status_having(values, seen_scans)
            elif facet in self.facets:
                kept &= self.facets[facet].having(values, level, self.size)
            else:  # a facet no object has: nothing has the chosen values
                kept[:] = False
        if search.year_from is not None or search.year_to is not None:
            kept &= self.year_level <= level
            if search.year_from is not None:
                kept &= self.year_end >= search.year_from
            if search.year_to is not None:
                kept &= self.year_begin <= search.year_to
        words = (search.text or "").strip().lower()
        if words:
            kept &= np.fromiter((words in t for t in self.texts), dtype=bool, count=self.size)
        return kept

    def search(
        self, search: Search, *, level: int, key_id: str | None, now: float, facets: Sequence[str]
    ) -> Found:
        """The page of ``search`` for a viewer of ``level`` (their key ``key_id``) at ``now``
        (epoch seconds), with the counts of each of ``facets`` (and of the scans' status)."""
        seen = self.access.visible(level, key_id, now)
        seen_scans = self.status_access.visible(level, key_id, now)
        kept = self._kept(search, level, seen_scans) & seen
        positions = np.flatnonzero(kept)
        page = positions[search.offset : search.offset + search.limit]
        counts: dict[str, list[tuple[str, int]]] = {}
        for name in facets:
            own = bool(search.chosen.get(name))  # a chosen facet counts over what the rest keep
            base = self._kept(search, level, seen_scans, skip=name) & seen if own else kept
            found = self.facets[name].counts(base, level) if name in self.facets else []
            counts[name] = sorted(found, key=lambda vn: (-vn[1], vn[0]))
        base = kept
        if search.chosen.get(self.status_facet):
            base = self._kept(search, level, seen_scans, skip=self.status_facet) & seen
        counts[self.status_facet] = self._status_counts(base, seen_scans)
        return Found([self.ids[p] for p in page], int(len(positions)), counts)

    def _status_counts(self, kept: np.ndarray, seen_scans: np.ndarray) -> list[tuple[str, int]]:
        rows = seen_scans & kept[self.status_position]
        pairs = np.unique(self.status_code[rows] * max(1, self.size) + self.status_position[rows])
        counted = np.bincount(pairs // max(1, self.size), minlength=len(self.status_values))
        found = [(self.status_values[i], int(n)) for i, n in enumerate(counted) if n]
        return sorted(found, key=lambda vn: (-vn[1], vn[0]))
