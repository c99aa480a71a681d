"""``/sparql``: a read-only SPARQL 1.1 Protocol endpoint in front of the triple store.

A thin proxy: the query goes to the store's query endpoint, and its answer comes back in the
format the client negotiated, produced by the store itself. Choices, and why:

Who sees what
    Each caller is answered by the dataset of their level: anyone by the public one, a key of
    any role by the restricted one, curators and admins by the whole collection. Each is a
    store of its own, holding each graph as its audience may see it (service.graphs.build),
    so no query shape (``GRAPH ?g``, ``FROM NAMED``, the union default graph, ``DESCRIBE``,
    property paths) can reach past it (docs/access.md).
Read-only
    The proxy only ever talks to the store's *query* endpoint, which cannot run updates, so
    nothing sent here can change data. Updates still get a clear 403 problem rather than a
    parser error: an ``update`` field, an ``application/sparql-update`` body, and update syntax
    sent as ``query`` (recognised by the first keyword after the prologue: a few regex steps,
    not a parser). Anything subtler is rejected by the store's parser: a 400 problem.
Negotiation
    The same first keyword tells a result-set query (SELECT, ASK: JSON, XML, CSV, TSV) from a
    graph query (CONSTRUCT, DESCRIBE: Turtle, N-Triples, JSON-LD, RDF/XML). ``Accept`` is
    matched with q-values and specificity; nothing acceptable gives 406.
Timeout
    One deadline per request covers connecting, evaluating and the whole answer. Oxigraph gets
    ``--timeout-s`` too, but it does not interrupt every kind of evaluation (a large ``VALUES``
    join or a sort runs on), and when it does cancel it has already answered 200 and appends
    "The SPARQL operation has been cancelled" to the body. So the proxy keeps its own deadline
    and looks for that text at the end of every answer. Before the first byte reaches the
    client, both become a 504 problem; later, the connection is dropped, so a cut-off answer
    never looks complete.
Row limit (SELECT)
    The truncation header must precede the body, so a result set is held until it is complete
    or row ``max_rows + 1`` begins, then sent whole (truncated to ``max_rows`` rows, closed so
    it stays valid, with ``X-Result-Truncated: true``). Holding it costs memory bounded by the
    limit (and by ``max_result_bytes``), and makes every failure a clean problem. Rows are
    counted without parsing: a C-speed upper bound (``,{`` for JSON, ``<result`` for XML, line
    breaks for CSV/TSV) covers most answers; only past the limit does an exact, string- and
    quote-aware scan find where to cut. Closing early also stops the store's work.
Graphs (CONSTRUCT, DESCRIBE)
    Streamed through untouched after the first 64 KiB, which are held so that a small answer,
    the usual case, is checked whole before anything is sent.

Modules: `protocol` (reading the request), `guard` (the checks on the query), `limits`,
`formats` (media types), `answer` (one request end to end), `proxy` (talking to the store and
relaying its answer), `rows` (counting result rows), `problems`; this one holds the routes.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Request
from fastapi.responses import Response
from starlette.concurrency import run_in_threadpool

from service.deps import SignedIn, authenticate
from service.errors import Unauthorized, problem_responses
from service.rdf.store import AsyncTripleStore, TripleStore
from service.sparql.answer import _answer
from service.sparql.formats import GRAPH_TYPES, RESULT_SET_TYPES, ROW_LIMIT_HEADER, TRUNCATED_HEADER
from service.sparql.limits import QueryLimits, _query_limits
from service.sparql.problems import SPARQL_ERRORS, _unavailable
from service.sparql.protocol import FORM, SPARQL_QUERY, _posted_query, protocol_query
from service.web.tool_pages import sparql_editor, wants_editor

router = APIRouter(tags=["sparql"])


async def _datasets(request: Request) -> dict[int, AsyncTripleStore]:
    """The store's datasets by the level of caller each answers (service.access.levels)."""
    datasets = getattr(request.app.state, "sparql_datasets", None)
    if not datasets:
        raise _unavailable("no triple store is configured")
    return {
        level: store.async_store if isinstance(store, TripleStore) else store
        for level, store in datasets.items()
    }


DatasetsDep = Annotated[dict[int, AsyncTripleStore], Depends(_datasets)]
QueryLimitsDep = Annotated[QueryLimits, Depends(_query_limits)]


_ANSWER_TYPES = {
    200: {
        "description": "The answer, in the negotiated format",
        "content": {media_type: {} for media_type in RESULT_SET_TYPES + GRAPH_TYPES},
        "headers": {
            TRUNCATED_HEADER: {
                "description": "`true` when a SELECT result set was cut after the row limit",
                "schema": {"type": "string"},
            },
            ROW_LIMIT_HEADER: {
                "description": "The row limit applied to SELECT result sets",
                "schema": {"type": "integer"},
            },
        },
    },
    # a key is optional; one that is sent must be valid (service.sparql.answer)
    **problem_responses(*SPARQL_ERRORS, Unauthorized),
}
_DATASET_PARAMETERS: list[dict[str, Any]] = [
    {
        "name": "default-graph-uri",
        "in": "query",
        "required": False,
        "schema": {"type": "array", "items": {"type": "string"}},
        "description": "Graphs merged into the default graph (repeatable)",
    },
    {
        "name": "named-graph-uri",
        "in": "query",
        "required": False,
        "schema": {"type": "array", "items": {"type": "string"}},
        "description": "Graphs available to GRAPH (repeatable)",
    },
]


@router.get(
    "/sparql",
    response_class=Response,
    responses=_ANSWER_TYPES,
    summary="Query the triple store (SPARQL 1.1 Protocol, read-only)",
    openapi_extra={
        "parameters": [
            {
                "name": "query",
                "in": "query",
                "required": True,
                "schema": {"type": "string"},
                "description": "A SPARQL query: SELECT, ASK, CONSTRUCT or DESCRIBE",
            },
            *_DATASET_PARAMETERS,
        ]
    },
)
async def sparql_get(request: Request, datasets: DatasetsDep, limits: QueryLimitsDep) -> Response:
    """Run a query given as ``?query=``; the format follows ``Accept``.

    SELECT and ASK: `application/sparql-results+json` (default), `…+xml`, `text/csv`,
    `text/tab-separated-values`. CONSTRUCT and DESCRIBE: `text/turtle` (default),
    `application/n-triples`, `application/ld+json`, `application/rdf+xml`. SELECT results
    stop after the row limit, with `X-Result-Truncated: true`.
    """
    if wants_editor(request):  # a browser: the query editor (service.web.tool_pages)
        return await run_in_threadpool(_editor, request)
    return await _answer(
        request, protocol_query(request.query_params.multi_items()), datasets, limits
    )


def _editor(request: Request) -> Response:
    # the page shows who is signed in: read the sign-in cookie as the pages do
    with request.app.state.session_factory() as session:
        request.state.signed_in = SignedIn.of(authenticate(request, session))
    request.state.page = True
    return sparql_editor(request)


@router.post(
    "/sparql",
    response_class=Response,
    responses=_ANSWER_TYPES,
    summary="Query the triple store (SPARQL 1.1 Protocol, read-only)",
    openapi_extra={
        "parameters": _DATASET_PARAMETERS,
        "requestBody": {
            "required": True,
            "content": {
                FORM: {
                    "schema": {
                        "type": "object",
                        "required": ["query"],
                        "properties": {
                            "query": {"type": "string"},
                            "default-graph-uri": {"type": "array", "items": {"type": "string"}},
                            "named-graph-uri": {"type": "array", "items": {"type": "string"}},
                        },
                    }
                },
                SPARQL_QUERY: {"schema": {"type": "string"}},
            },
        },
    },
)
async def sparql_post(request: Request, datasets: DatasetsDep, limits: QueryLimitsDep) -> Response:
    """Run a query sent as a form (``query=``) or as an ``application/sparql-query`` body
    (dataset parameters then in the URL). Formats and limits as for GET."""
    return await _answer(request, await _posted_query(request), datasets, limits)
