"""The one place a list's paging is defined (issue 19): the ``limit`` and ``offset`` query
parameters with their bounds, and the RFC 8288 ``Link`` header (``rel="next"``, ``"prev"``,
``"first"``) every page carries."""

from __future__ import annotations

from typing import Annotated

from fastapi import Query, Request, Response

__all__ = ["MAX_LIMIT", "MAX_OFFSET", "Limit", "Offset", "link_pages"]

MAX_LIMIT = 500
#: Far beyond any collection; an offset past 2^63 overflowed the database's OFFSET (a 500).
MAX_OFFSET = 1_000_000_000

Limit = Annotated[int, Query(ge=1, le=MAX_LIMIT, description="Items on a page")]
Offset = Annotated[
    int, Query(ge=0, le=MAX_OFFSET, description="Items skipped before the page (at most 1e9)")
]


def link_pages(
    request: Request, response: Response, *, limit: int, offset: int, total: int | None,
    returned: int,
) -> None:  # fmt: skip
    """Set ``Link`` on ``response``: the next page (when ``total`` says there is one, or, with
    no total, when this page was full), the previous one and the first, each this request's
    URL with only ``offset`` and ``limit`` changed."""
    more = offset + limit < total if total is not None else returned >= limit
    links = []
    if more:
        links.append((offset + limit, "next"))
    if offset > 0:
        links.append((max(0, offset - limit), "prev"))
    links.append((0, "first"))
    response.headers["Link"] = ", ".join(
        f'<{request.url.include_query_params(offset=at, limit=limit)}>; rel="{rel}"'
        for at, rel in links
    )
