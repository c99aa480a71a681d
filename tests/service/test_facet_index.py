"""The in-memory facet index (service.objects.facet_index): counts over what the other
facets keep, and nothing counted that its viewer may not see."""

from __future__ import annotations

import math

import numpy as np

from service.objects.facet_index import (
    AccessColumns,
    FacetColumns,
    FacetIndex,
    ObjectColumns,
    Search,
    StatusColumns,
)

NOW = 1_000_000.0


def access(levels: list[int], public_from=None, owners=None) -> AccessColumns:  # type: ignore[no-untyped-def]
    n = len(levels)
    return AccessColumns(
        np.array(levels),
        np.array(public_from or [math.inf] * n, dtype=float),
        owners or [None] * n,
    )


def index() -> FacetIndex:
    # objects newest first: a (public), b (public), c (private, owned by key k), d (embargoed)
    objects = ObjectColumns(
        ["a", "b", "c", "d"],
        ["Egg and dart cornice A-1", "Plain cornice B-2", "Secret buck C-3", "Late mould D-4"],
        access([0, 0, 2, 2], [math.inf, math.inf, math.inf, NOW - 1], [None, None, "k", None]),
    )
    rows = [  # (position, facet, value, level, year begin, year end)
        (0, "kind", "moulding", 0, None, None),
        (1, "kind", "moulding", 0, None, None),
        (2, "kind", "buck", 0, None, None),
        (3, "kind", "mould", 0, None, None),
        (0, "pattern", "egg-and-dart", 0, None, None),
        (0, "pattern", "dentil", 0, None, None),
        (2, "pattern", "dentil", 0, None, None),
        (0, "maker", "Jackson", 1, None, None),  # a maker withheld from anonymous viewers
        (1, "maker", "Jackson", 0, None, None),
        (0, "century", "1800s", 0, 1815, 1818),
        (1, "century", "1800s", 0, 1850, 1851),
    ]
    facets = FacetColumns(
        np.array([r[0] for r in rows]),
        [r[1] for r in rows],
        [r[2] for r in rows],
        np.array([r[3] for r in rows]),
        np.array([np.nan if r[4] is None else r[4] for r in rows], dtype=float),
        np.array([np.nan if r[5] is None else r[5] for r in rows], dtype=float),
    )
    statuses = StatusColumns(np.array([0, 1, 1]), ["ready", "ready", "pending"], access([0, 2, 0]))
    return FacetIndex(objects, facets, statuses)


def found(search: Search, level: int = 0, key: str | None = None):  # type: ignore[no-untyped-def]
    return index().search(
        search, level=level, key_id=key, now=NOW, facets=("kind", "pattern", "maker", "century")
    )


def test_everything_a_visitor_may_see_is_counted_and_nothing_else() -> None:
    result = found(Search())
    assert result.ids == ["a", "b", "d"]  # c is private; d's embargo has ended
    assert result.total == 3
    assert dict(result.counts["kind"]) == {"moulding": 2, "mould": 1}
    assert dict(result.counts["pattern"]) == {"egg-and-dart": 1, "dentil": 1}
    assert dict(result.counts["maker"]) == {"Jackson": 1}  # a's maker row is level 1
    assert dict(result.counts["status"]) == {"ready": 1, "pending": 1}  # b's ready scan is private


def test_a_key_sees_what_it_owns_and_curators_everything() -> None:
    assert found(Search(), level=1, key="k").ids == ["a", "b", "c", "d"]
    curator = found(Search(), level=2)
    assert curator.total == 4
    assert dict(curator.counts["maker"]) == {"Jackson": 2}
    assert dict(curator.counts["status"]) == {"ready": 2, "pending": 1}


def test_a_chosen_facet_counts_over_what_the_others_keep() -> None:
    result = found(Search({"pattern": frozenset({"dentil"})}), level=2)
    assert result.ids == ["a", "c"]
    assert dict(result.counts["pattern"]) == {"dentil": 2, "egg-and-dart": 1}  # its own: all
    assert dict(result.counts["kind"]) == {"moulding": 1, "buck": 1}
    both = found(Search({"pattern": frozenset({"dentil"}), "kind": frozenset({"buck"})}), level=2)
    assert both.ids == ["c"]
    assert dict(both.counts["kind"]) == {"moulding": 1, "buck": 1}  # over dentil's objects


def test_dates_words_paging_and_statuses() -> None:
    assert found(Search(year_from=1840)).ids == ["b"]
    assert found(Search(year_to=1816)).ids == ["a"]
    assert found(Search(year_from=1700, year_to=1900)).ids == ["a", "b"]  # d is undated
    assert found(Search(text="plain")).ids == ["b"]
    assert found(Search(text="d-4")).ids == ["d"]
    assert found(Search(limit=1, offset=1)).ids == ["b"]
    assert found(Search({"status": frozenset({"pending"})})).ids == ["b"]
    assert found(Search({"status": frozenset({"ready"})})).ids == ["a"]  # b's is private
    assert found(Search({"pattern": frozenset({"nothing-has-it"})})).total == 0
    assert found(Search({"no-such-facet": frozenset({"x"})})).total == 0
