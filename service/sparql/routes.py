"""``/sparql``: a read-only SPARQL 1.1 Protocol endpoint in front of the triple store.

A thin proxy: the query goes to the store's query endpoint, and its answer comes back in the
format the client negotiated, produced by the store itself. Choices, and why:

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
"""

from __future__ import annotations

import asyncio
import logging
import re
from collections.abc import AsyncIterator, Callable, Sequence
from dataclasses import dataclass, field
from typing import Annotated, Any
from urllib.parse import parse_qsl

import httpx
from fastapi import APIRouter, Depends, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response, StreamingResponse
from starlette.types import Send

from service.deps import current_key
from service.errors import (
    AppError,
    PayloadTooLarge,
    ServiceUnavailable,
    UnsupportedMediaType,
    problem_responses,
)
from service.negotiation import negotiate
from service.rdf.store import (
    AsyncTripleStore,
    StoreRejected,
    StoreTimeout,
    StoreUnavailable,
    TripleStore,
)
from service.sparql.gate import QueryGate, Slot, TooManyQueries
from service.sparql.lexer import nesting_depth, reaches_out

log = logging.getLogger(__name__)
router = APIRouter(tags=["sparql"])

SPARQL_JSON = "application/sparql-results+json"
SPARQL_XML = "application/sparql-results+xml"
CSV = "text/csv"
TSV = "text/tab-separated-values"
TURTLE = "text/turtle"
N_TRIPLES = "application/n-triples"
JSON_LD = "application/ld+json"
RDF_XML = "application/rdf+xml"

# Server preference first: it breaks ties between equally acceptable types.
RESULT_SET_TYPES = (SPARQL_JSON, SPARQL_XML, CSV, TSV)
GRAPH_TYPES = (TURTLE, N_TRIPLES, JSON_LD, RDF_XML)
# Other names clients use for the same formats (SPARQLWrapper sends application/turtle, ...).
RESULT_SET_ALIASES = {
    "application/json": SPARQL_JSON,
    "application/xml": SPARQL_XML,
    "text/xml": SPARQL_XML,
    "text/tsv": TSV,
}
GRAPH_ALIASES = {
    "application/turtle": TURTLE,
    "application/x-turtle": TURTLE,
    "application/json": JSON_LD,
    "application/xml": RDF_XML,
    "text/xml": RDF_XML,
}

FORM = "application/x-www-form-urlencoded"
SPARQL_QUERY = "application/sparql-query"
SPARQL_UPDATE = "application/sparql-update"

DEFAULT_TIMEOUT_SECONDS = 10.0
DEFAULT_MAX_ROWS = 10_000
DEFAULT_MAX_RESULT_BYTES = 64 * 1024 * 1024
MAX_REQUEST_BYTES = 1024 * 1024
# Real queries nest a few levels; 1,000 nested groups crash Oxigraph 0.5.13 (its recursive
# parser overflows the stack and the process dies), 100 do not.
MAX_NESTING_DEPTH = 64
STREAM_PREFETCH_BYTES = 64 * 1024
BATCH_BYTES = 64 * 1024  # Oxigraph writes ~1 KiB chunks; scan and relay in batches of these
# The HTTP client's own timeout stays behind the deadline, so the deadline decides.
CLIENT_TIMEOUT_SLACK_SECONDS = 5.0
RETRY_AFTER_SECONDS = "5"

TRUNCATED_HEADER = "X-Result-Truncated"
ROW_LIMIT_HEADER = "X-Result-Row-Limit"
# What Oxigraph appends to an answer it has begun when its --timeout-s cancels the query.
OXIGRAPH_CANCELLED = b"The SPARQL operation has been cancelled"

UPDATE_KEYWORDS = frozenset(
    {"INSERT", "DELETE", "LOAD", "CLEAR", "CREATE", "DROP", "COPY", "MOVE", "ADD", "WITH"}
)
GRAPH_FORMS = frozenset({"CONSTRUCT", "DESCRIBE"})


# -- problems ---------------------------------------------------------------------------------


class InvalidQuery(AppError):
    status, type_slug, title = 400, "invalid-query", "The SPARQL request is not valid"


class ReadOnlyEndpoint(AppError):
    status, type_slug, title = 403, "read-only", "This SPARQL endpoint is read-only"


class NotAcceptable(AppError):
    status, type_slug, title = 406, "not-acceptable", "No acceptable format for this answer"


class QueryTimeout(AppError):
    status, type_slug, title = 504, "query-timeout", "The query took too long"
    # our deadline passed before the store answered or cancelled: it may still be evaluating
    store_still_working = False


class FederatedQueryRefused(AppError):
    status, type_slug, title = 400, "federated-query", "This endpoint does not query other servers"


class ResultStreamAborted(Exception):
    """Raised inside a streamed answer that must not look complete."""


class DroppableStreamingResponse(StreamingResponse):
    """A streamed answer that, on `ResultStreamAborted`, stops without ending its body.

    The server then closes the connection (uvicorn logs one line), so the client sees a cut
    transfer rather than a short document. Raising instead would reach the catch-all error
    handler, which logs a traceback and can no longer answer anyway.
    """

    #: Called once the answer is over, however it ended (the query's gate slot).
    on_close: Callable[[], None] | None = None

    async def stream_response(self, send: Send) -> None:
        try:
            await self._stream(send)
        finally:
            if self.on_close is not None:
                self.on_close()

    async def _stream(self, send: Send) -> None:
        await send(
            {"type": "http.response.start", "status": self.status_code, "headers": self.raw_headers}
        )
        try:
            async for chunk in self.body_iterator:
                body = chunk if isinstance(chunk, bytes | memoryview) else chunk.encode()
                await send({"type": "http.response.body", "body": body, "more_body": True})
        except ResultStreamAborted:
            return
        finally:
            # A client that went away must not leave the store's answer open until GC.
            close = getattr(self.body_iterator, "aclose", None)
            if close is not None:
                await close()
        await send({"type": "http.response.body", "body": b"", "more_body": False})


def _unavailable(detail: str) -> ServiceUnavailable:
    error = ServiceUnavailable(detail)
    error.headers["Retry-After"] = RETRY_AFTER_SECONDS
    return error


def _timed_out(limits: QueryLimits, *, store_still_working: bool = False) -> QueryTimeout:
    error = QueryTimeout(
        f"the query did not finish within {limits.timeout_seconds:g} s; "
        "make it more selective or ask for fewer results",
        timeout_seconds=limits.timeout_seconds,
    )
    error.store_still_working = store_still_working
    return error


def _refused_update() -> ReadOnlyEndpoint:
    return ReadOnlyEndpoint(
        "SPARQL Update is not accepted here; this endpoint answers queries only "
        "(SELECT, ASK, CONSTRUCT, DESCRIBE)"
    )


def _rejected(exc: StoreRejected) -> AppError:
    if exc.status_code == 400:
        return InvalidQuery(exc.message)
    if exc.status_code == 413:
        return PayloadTooLarge(exc.message)
    # Anything else means the proxy and the store disagree (a wrong URL, say): not the client.
    log.warning("the triple store refused a query: %s", exc)
    return _unavailable(f"the triple store refused the request (HTTP {exc.status_code})")


SPARQL_ERRORS = (
    InvalidQuery,
    ReadOnlyEndpoint,
    NotAcceptable,
    PayloadTooLarge,
    UnsupportedMediaType,
    ServiceUnavailable,
    QueryTimeout,
    FederatedQueryRefused,
    TooManyQueries,
)


# -- dependencies -----------------------------------------------------------------------------


@dataclass(frozen=True)
class QueryLimits:
    """Per-request limits, from settings (``sparql_*``), with defaults until they exist."""

    timeout_seconds: float = DEFAULT_TIMEOUT_SECONDS
    max_rows: int = DEFAULT_MAX_ROWS  # 0: no limit, SELECT answers are streamed too
    max_result_bytes: int = DEFAULT_MAX_RESULT_BYTES


async def _triple_store(request: Request) -> AsyncTripleStore:
    store = getattr(request.app.state, "triple_store", None)
    if isinstance(store, TripleStore):
        return store.async_store
    if isinstance(store, AsyncTripleStore):
        return store
    raise _unavailable("no triple store is configured")


async def _query_limits(request: Request) -> QueryLimits:
    settings = getattr(request.app.state, "settings", None)
    return QueryLimits(
        timeout_seconds=float(getattr(settings, "sparql_timeout_seconds", DEFAULT_TIMEOUT_SECONDS)),
        max_rows=int(getattr(settings, "sparql_max_rows", DEFAULT_MAX_ROWS)),
        max_result_bytes=int(
            getattr(settings, "sparql_max_result_bytes", DEFAULT_MAX_RESULT_BYTES)
        ),
    )


TripleStoreDep = Annotated[AsyncTripleStore, Depends(_triple_store)]
QueryLimitsDep = Annotated[QueryLimits, Depends(_query_limits)]


# -- the request ------------------------------------------------------------------------------


@dataclass
class SparqlQuery:
    """One protocol request: the query and the dataset it names."""

    text: str
    default_graph_uris: list[str] = field(default_factory=list)
    named_graph_uris: list[str] = field(default_factory=list)


def protocol_query(fields: Sequence[tuple[str, str]]) -> SparqlQuery:
    """The query in a request's parameters; other parameters are ignored.

    Raises
    ------
    ReadOnlyEndpoint
        For an ``update`` parameter.
    InvalidQuery
        Without exactly one ``query``.
    """
    queries: list[str] = []
    sparql = SparqlQuery("")
    for name, value in fields:
        if name == "query":
            queries.append(value)
        elif name == "default-graph-uri":
            sparql.default_graph_uris.append(value)
        elif name == "named-graph-uri":
            sparql.named_graph_uris.append(value)
        elif name == "update":
            raise _refused_update()
    if len(queries) != 1:
        raise InvalidQuery(
            "send exactly one query: ?query= in the URL, a query= form field, "
            f"or an {SPARQL_QUERY} body (got {len(queries)})"
        )
    sparql.text = queries[0]
    return sparql


async def _read_body(request: Request) -> bytes:
    declared = request.headers.get("content-length", "")
    if declared.isdigit() and int(declared) > MAX_REQUEST_BYTES:
        raise PayloadTooLarge(f"a SPARQL request may have at most {MAX_REQUEST_BYTES} bytes")
    body = bytearray()
    async for chunk in request.stream():
        body += chunk
        if len(body) > MAX_REQUEST_BYTES:
            raise PayloadTooLarge(f"a SPARQL request may have at most {MAX_REQUEST_BYTES} bytes")
    return bytes(body)


async def _posted_query(request: Request) -> SparqlQuery:
    content_type = request.headers.get("content-type", "").partition(";")[0].strip().lower()
    if content_type == SPARQL_UPDATE:
        raise _refused_update()
    if content_type not in (FORM, SPARQL_QUERY):
        raise UnsupportedMediaType(
            f"POST a query as {FORM} (a query= field) or as {SPARQL_QUERY}, "
            f"not {content_type or 'without a Content-Type'}"
        )
    body = await _read_body(request)
    try:
        if content_type == FORM:
            return protocol_query(
                parse_qsl(body.decode("utf-8"), keep_blank_values=True, errors="strict")
            )
        # A direct POST names its dataset in the URL; a query there too is ambiguous.
        url_fields = request.query_params.multi_items()
        return protocol_query([("query", body.decode("utf-8")), *url_fields])
    except UnicodeDecodeError as exc:
        raise InvalidQuery(f"the request is not valid UTF-8: {exc}") from exc


_PROLOGUE = re.compile(
    r"(?:\s++|#[^\n]*+|PREFIX\s*+[^\s:<]*+:\s*+<[^>]*+>|BASE\s*+<[^>]*+>)*+", re.IGNORECASE
)
_KEYWORD = re.compile(r"[A-Za-z]++")


def query_form(text: str) -> str:
    """The first keyword after the prologue (comments, PREFIX, BASE), upper-cased.

    ``"SELECT"``, ``"CONSTRUCT"``, ``"INSERT"``, ...; ``""`` when there is none.
    """
    prologue = _PROLOGUE.match(text)
    keyword = _KEYWORD.match(text, prologue.end() if prologue else 0)
    return keyword.group().upper() if keyword else ""


# -- counting rows ----------------------------------------------------------------------------


_QUOTE, _BACKSLASH, _OPEN_BRACKET, _NEWLINE = b'"'[0], b"\\"[0], b"["[0], b"\n"[0]
_WHITESPACE = b" \t\r\n"


class RowScanner:
    """Counts the rows of a result set as its bytes arrive, to cut it after ``limit`` rows.

    Call `scan` with the whole buffer after each chunk (the buffer only grows). It returns
    the offset of row ``limit + 1`` once that row begins: ``buffer[:offset] + closing`` is
    then a complete document of ``limit`` rows. A cheap upper bound on the rows is kept until
    it passes ``limit``; from then on an exact scan runs (once over what came before).
    """

    closing = b""
    _BOUND_PATTERN = b""  # each occurrence may begin a row
    _BOUND_BASE = 0  # rows begun <= occurrences + _BOUND_BASE

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self.rows = 0  # rows begun, exactly (exact mode only)
        self.last_row_start: int | None = None
        self._exact = False
        self._bound = self._BOUND_BASE
        self._bounded = 0  # occurrences starting before this are in the bound
        self._position = 0  # exact mode: bytes before it are scanned

    def scan(self, buffer: bytes | bytearray) -> int | None:
        if not self._exact:
            self._bound += self._count_bound(buffer)
            if self._bound <= self.limit:
                return None
            self._exact = True
        return self._scan_exactly(buffer)

    def start_of_last_row(self, buffer: bytes | bytearray) -> int | None:
        """Where the last row that has begun starts (``None``: none has), to cut there."""
        if not self._exact:
            self._exact = True
            self._scan_exactly(buffer)
        return self.last_row_start

    def _count_bound(self, buffer: bytes | bytearray) -> int:
        occurrences = buffer.count(self._BOUND_PATTERN, self._bounded)
        # An occurrence straddling the end is complete, and counted, next time.
        self._bounded = max(self._bounded, len(buffer) - len(self._BOUND_PATTERN) + 1)
        return occurrences

    def _row_begins(self, offset: int) -> int | None:
        self.rows += 1
        self.last_row_start = offset
        return offset if self.rows > self.limit else None

    def _scan_exactly(self, buffer: bytes | bytearray) -> int | None:
        raise NotImplementedError


def _before_open_separator(buffer: bytes | bytearray, start: int) -> int:
    """The end of ``buffer``, moved back before a trailing ``[``/``,`` and whitespace, which
    the next chunk may turn into the start of a row."""
    stop = len(buffer)
    while stop > start and buffer[stop - 1] in _WHITESPACE:
        stop -= 1
    if stop > start and buffer[stop - 1] in b"[,":
        return stop - 1
    return len(buffer)


class JsonRowScanner(RowScanner):
    """SPARQL JSON: a row is an object in ``bindings``, the only array that holds objects, so
    it follows ``[`` or ``,`` outside strings; whitespace may lie between (Fuseki)."""

    closing = b"]}}"
    _BOUND_BASE = 1  # the first row follows "[", later ones ","
    _FIRST_ROW = re.compile(rb"\[[ \t\r\n]*+\{")
    _NEXT_ROW = re.compile(rb",[ \t\r\n]*+\{")

    def __init__(self, limit: int) -> None:
        super().__init__(limit)
        self._in_string = False

    def _count_bound(self, buffer: bytes | bytearray) -> int:
        # Occurrences inside strings only loosen the bound.
        stop = _before_open_separator(buffer, self._bounded)
        occurrences = len(self._NEXT_ROW.findall(buffer, self._bounded, stop))
        self._bounded = max(self._bounded, stop)
        return occurrences

    def _odd_quotes(self, buffer: bytes | bytearray, start: int, stop: int) -> bool:
        """Whether an odd number of unescaped quotes lies in ``buffer[start:stop]``."""
        if buffer.find(b"\\", start, stop) < 0:
            return buffer.count(b'"', start, stop) % 2 == 1
        # Drop escaped backslashes first; every quote still after a backslash is escaped.
        span = bytes(buffer[start:stop]).replace(b"\\\\", b"")
        return (span.count(b'"') - span.count(b'\\"')) % 2 == 1

    def _scan_exactly(self, buffer: bytes | bytearray) -> int | None:
        position, in_string = self._position, self._in_string
        while True:
            pattern = self._FIRST_ROW if self.rows == 0 else self._NEXT_ROW
            candidate = pattern.search(buffer, position)
            if candidate is None:
                # Stop before what the next chunk may complete: an escape, or "[" / ",".
                stop = len(buffer)
                while stop > position and buffer[stop - 1] == _BACKSLASH:
                    stop -= 1
                if stop == len(buffer):
                    stop = _before_open_separator(buffer, position)
                if self._odd_quotes(buffer, position, stop):
                    in_string = not in_string
                position = stop
                break
            at = candidate.start()
            if self._odd_quotes(buffer, position, at):
                in_string = not in_string
            if in_string:
                position = at + 1
                continue
            cut = self._row_begins(at + 1 if buffer[at] == _OPEN_BRACKET else at)
            position = candidate.end()
            if cut is not None:
                self._position, self._in_string = position, in_string
                return cut
        self._position, self._in_string = position, in_string
        return None


class XmlRowScanner(RowScanner):
    """SPARQL XML: a row is a ``<result>`` element; ``<`` in text is always escaped."""

    closing = b"</results></sparql>"
    _BOUND_PATTERN = b"<result"
    _BOUND_BASE = -1  # <results> matches too
    _ROW = re.compile(rb"<result[\s/>]")

    def _scan_exactly(self, buffer: bytes | bytearray) -> int | None:
        while (row := self._ROW.search(buffer, self._position)) is not None:
            self._position = row.end()
            cut = self._row_begins(row.start())
            if cut is not None:
                return cut
        self._position = max(self._position, len(buffer) - len(b"<result"))
        return None


class TsvRowScanner(RowScanner):
    """TSV: one row a line after the header line; values never hold a raw line break."""

    _BOUND_PATTERN = b"\n"

    def __init__(self, limit: int) -> None:
        super().__init__(limit)
        self._lines = 0  # complete lines
        self._line_open = False  # a line has begun at self._position's line

    def _line_begins(self, offset: int) -> int | None:
        self._line_open = True
        return self._row_begins(offset) if self._lines >= 1 else None

    def _scan_exactly(self, buffer: bytes | bytearray) -> int | None:
        position, end = self._position, len(buffer)
        while position < end:
            if not self._line_open and (cut := self._line_begins(position)) is not None:
                self._position = position
                return cut
            newline = buffer.find(b"\n", position)
            if newline < 0:
                position = end
                break
            position = newline + 1
            self._lines += 1
            self._line_open = False
        self._position = position
        return None


class CsvRowScanner(TsvRowScanner):
    """CSV: like TSV, but a quoted value may hold line breaks (quotes double inside)."""

    _PLAIN = re.compile(rb'[^"\n]*+')

    def __init__(self, limit: int) -> None:
        super().__init__(limit)
        self._in_quotes = False

    def _scan_exactly(self, buffer: bytes | bytearray) -> int | None:
        position, end = self._position, len(buffer)
        while position < end:
            if self._in_quotes:
                closing_quote = buffer.find(b'"', position)
                if closing_quote < 0:
                    position = end
                    break
                position = closing_quote + 1  # a doubled quote reopens at once: same parity
                self._in_quotes = False
                continue
            if not self._line_open and (cut := self._line_begins(position)) is not None:
                self._position = position
                return cut
            plain = self._PLAIN.match(buffer, position)
            position = plain.end() if plain else position
            if position == end:
                break
            if buffer[position] == _QUOTE:
                self._in_quotes = True
            else:  # a line break
                self._lines += 1
                self._line_open = False
            position += 1
        self._position = position
        return None


ROW_SCANNERS: dict[str, type[RowScanner]] = {
    SPARQL_JSON: JsonRowScanner,
    SPARQL_XML: XmlRowScanner,
    CSV: CsvRowScanner,
    TSV: TsvRowScanner,
}


def _cut_short(body: bytes | bytearray, media_type: str) -> str | None:
    """Why a finished answer is not a whole document, or ``None`` when it may be.

    Oxigraph reports a failure after it has begun an answer by appending the message.
    """
    tail = bytes(body[-256:]).rstrip()
    if tail.endswith(OXIGRAPH_CANCELLED):
        return "timeout"
    if media_type in (SPARQL_JSON, JSON_LD) and not tail.endswith((b"}", b"]")):
        return "unterminated JSON"
    if media_type in (SPARQL_XML, RDF_XML) and not tail.endswith(b">"):
        return "unterminated XML"
    return None


def _raise_if_cut_short(body: bytes | bytearray, media_type: str, limits: QueryLimits) -> None:
    reason = _cut_short(body, media_type)
    if reason == "timeout":
        raise _timed_out(limits)
    if reason is not None:
        log.warning("the triple store's answer ended early (%s): %r", reason, bytes(body[-200:]))
        raise _unavailable("the triple store failed while answering; retry shortly")


# -- answering --------------------------------------------------------------------------------


async def _open_answer(
    store: AsyncTripleStore,
    sparql: SparqlQuery,
    media_type: str,
    limits: QueryLimits,
    deadline: float,
) -> httpx.Response:
    try:
        async with asyncio.timeout_at(deadline):
            return await store.open_query(
                sparql.text,
                media_type,
                default_graph_uris=sparql.default_graph_uris,
                named_graph_uris=sparql.named_graph_uris,
                timeout_seconds=limits.timeout_seconds + CLIENT_TIMEOUT_SLACK_SECONDS,
            )
    except (TimeoutError, StoreTimeout) as exc:
        raise _timed_out(limits, store_still_working=True) from exc
    except StoreRejected as exc:
        raise _rejected(exc) from exc
    except StoreUnavailable as exc:
        log.warning("triple store unavailable: %s", exc)
        raise _unavailable("the triple store is unreachable or failing; retry shortly") from exc


def _cut_point(scanner: RowScanner, body: bytearray, limits: QueryLimits) -> int | None:
    """Where to cut the result set so far: after the row limit, or before the row that
    crosses the byte cap; ``None`` to read on."""
    cut = scanner.scan(body)
    if cut is None and len(body) > limits.max_result_bytes:
        cut = scanner.start_of_last_row(body)
        if cut is None:
            raise _unavailable("the result set has no row within the byte cap")
    return cut


async def _limited_result_set(
    answer: httpx.Response,
    media_type: str,
    headers: dict[str, str],
    limits: QueryLimits,
    deadline: float,
) -> Response:
    scanner = ROW_SCANNERS[media_type](limits.max_rows)
    body = bytearray()
    cut: int | None = None
    try:
        async with asyncio.timeout_at(deadline):
            unscanned = 0
            async for chunk in answer.aiter_raw():
                body += chunk
                unscanned += len(chunk)
                if unscanned >= BATCH_BYTES:  # scanning per ~1 KiB chunk costs more than it saves
                    unscanned = 0
                    cut = _cut_point(scanner, body, limits)
                    if cut is not None:
                        break  # closing the answer stops the store's work too
            else:
                cut = _cut_point(scanner, body, limits)
    except TimeoutError as exc:
        raise _timed_out(limits, store_still_working=True) from exc
    except httpx.TransportError as exc:
        log.warning("the triple store broke off an answer: %r", exc)
        raise _unavailable("the triple store failed while answering; retry shortly") from exc
    finally:
        await answer.aclose()
    headers[ROW_LIMIT_HEADER] = str(limits.max_rows)
    if cut is None:
        _raise_if_cut_short(body, media_type, limits)
        content = bytes(body)
    else:
        content = bytes(body[:cut]) + scanner.closing
        headers[TRUNCATED_HEADER] = "true"
    return Response(
        content, headers=headers, media_type=answer.headers.get("content-type", media_type)
    )


async def _streamed(
    answer: httpx.Response,
    media_type: str,
    headers: dict[str, str],
    limits: QueryLimits,
    deadline: float,
) -> Response:
    chunks = answer.aiter_raw()
    head = bytearray()
    finished = False
    try:
        while len(head) < STREAM_PREFETCH_BYTES:
            async with asyncio.timeout_at(deadline):
                chunk = await anext(chunks, None)
            if chunk is None:
                finished = True
                break
            head += chunk
    except TimeoutError as exc:
        await answer.aclose()
        raise _timed_out(limits, store_still_working=True) from exc
    except httpx.TransportError as exc:
        await answer.aclose()
        log.warning("the triple store broke off an answer: %r", exc)
        raise _unavailable("the triple store failed while answering; retry shortly") from exc
    except BaseException:
        await answer.aclose()
        raise
    content_type = answer.headers.get("content-type", media_type)
    if finished:
        await answer.aclose()
        _raise_if_cut_short(head, media_type, limits)
        return Response(bytes(head), headers=headers, media_type=content_type)
    return DroppableStreamingResponse(
        _relay(answer, chunks, bytes(head), media_type, deadline),
        headers=headers,
        media_type=content_type,
    )


async def _relay(
    answer: httpx.Response,
    chunks: AsyncIterator[bytes],
    head: bytes,
    media_type: str,
    deadline: float,
) -> AsyncIterator[bytes]:
    # The last bytes are held back until the end, to look for a failure message there.
    held_back = len(OXIGRAPH_CANCELLED) + 256
    pending = bytearray(head)
    finished = False
    try:
        while not finished:
            try:
                # One batch per send: relaying each ~1 KiB chunk costs a send apiece.
                async with asyncio.timeout_at(deadline):
                    while len(pending) < BATCH_BYTES + held_back:
                        chunk = await anext(chunks, None)
                        if chunk is None:
                            finished = True
                            break
                        pending += chunk
            except TimeoutError:
                raise ResultStreamAborted("the query ran past its deadline mid-answer") from None
            except httpx.TransportError as exc:
                raise ResultStreamAborted(f"the triple store broke off: {exc!r}") from None
            if not finished:
                yield bytes(pending[:-held_back])
                del pending[:-held_back]
        reason = _cut_short(pending, media_type)
        if reason is not None:
            raise ResultStreamAborted(f"the triple store's answer ended early ({reason})")
        yield bytes(pending)
    except ResultStreamAborted as exc:
        log.warning("dropping a streamed SPARQL answer: %s", exc)
        raise
    finally:
        await answer.aclose()


async def _answer(
    request: Request, sparql: SparqlQuery, store: AsyncTripleStore, limits: QueryLimits
) -> Response:
    form = query_form(sparql.text)
    if form in UPDATE_KEYWORDS:
        raise _refused_update()
    reaching = reaches_out(sparql.text)
    if reaching is not None:
        raise FederatedQueryRefused(
            f"{reaching} is not accepted here: this endpoint answers from the collection's own "
            "store and never sends requests to other servers (SPARQL 1.1 Federated Query)",
            keyword=reaching,
        )
    depth = nesting_depth(sparql.text)
    if depth > MAX_NESTING_DEPTH:
        raise InvalidQuery(
            f"the query nests {depth} levels of brackets; at most {MAX_NESTING_DEPTH} are accepted",
            depth=depth,
            max_depth=MAX_NESTING_DEPTH,
        )
    result_set = form not in GRAPH_FORMS
    offers = RESULT_SET_TYPES if result_set else GRAPH_TYPES
    media_type = negotiate(
        request.headers.get("accept"), offers, RESULT_SET_ALIASES if result_set else GRAPH_ALIASES
    )
    if media_type is None:
        raise NotAcceptable(
            f"a {form or 'SPARQL'} answer can be sent as {', '.join(offers)}",
            acceptable=list(offers),
        )
    slot = await _admit(request)
    try:
        deadline = asyncio.get_running_loop().time() + limits.timeout_seconds
        answer = await _open_answer(store, sparql, media_type, limits, deadline)
        headers = {"Vary": "Accept"}
        if result_set and limits.max_rows > 0:
            response = await _limited_result_set(answer, media_type, headers, limits, deadline)
        else:
            response = await _streamed(answer, media_type, headers, limits, deadline)
    except QueryTimeout as exc:
        slot.release()
        if exc.store_still_working:
            _stop_runaway(request)
        raise
    except BaseException:
        slot.release()
        raise
    if isinstance(response, DroppableStreamingResponse):
        response.on_close = slot.release  # the store works until the stream ends
    else:
        slot.release()  # the whole answer is in hand: sending it costs the store nothing
    return response


def _stop_runaway(request: Request) -> None:
    """The store may still be evaluating a query we gave up on, and Oxigraph does not cancel
    every kind (sorts, VALUES joins run on for minutes): `heritage serve` sets a handler
    that recycles the embedded store. An external store is left to its own timeout."""
    handler = getattr(request.app.state, "runaway_query_handler", None)
    if handler is not None:
        handler("a query ran past its deadline")


async def _admit(request: Request) -> Slot:
    """A gate slot for this request: anonymous callers are capped by address (429 past it);
    a valid API key is always admitted, an invalid one is a 401."""
    gate = getattr(request.app.state, "sparql_gate", None)
    if gate is None:
        settings = getattr(request.app.state, "settings", None)
        gate = request.app.state.sparql_gate = QueryGate(
            per_client=int(getattr(settings, "sparql_anonymous_per_client", 2)),
            total=int(getattr(settings, "sparql_anonymous_total", 4)),
        )
    if request.headers.get("authorization") is not None and hasattr(
        request.app.state, "session_factory"
    ):
        await run_in_threadpool(_authenticate, request)
        return gate.enter(None)
    return gate.enter(request.client.host if request.client else "unknown")


def _authenticate(request: Request) -> None:
    with request.app.state.session_factory() as session:
        current_key(request, session)


# -- routes -----------------------------------------------------------------------------------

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
    **problem_responses(*SPARQL_ERRORS),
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
async def sparql_get(request: Request, store: TripleStoreDep, limits: QueryLimitsDep) -> Response:
    """Run a query given as ``?query=``; the format follows ``Accept``.

    SELECT and ASK: `application/sparql-results+json` (default), `…+xml`, `text/csv`,
    `text/tab-separated-values`. CONSTRUCT and DESCRIBE: `text/turtle` (default),
    `application/n-triples`, `application/ld+json`, `application/rdf+xml`. SELECT results
    stop after the row limit, with `X-Result-Truncated: true`.
    """
    return await _answer(request, protocol_query(request.query_params.multi_items()), store, limits)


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
async def sparql_post(request: Request, store: TripleStoreDep, limits: QueryLimitsDep) -> Response:
    """Run a query sent as a form (``query=``) or as an ``application/sparql-query`` body
    (dataset parameters then in the URL). Formats and limits as for GET."""
    return await _answer(request, await _posted_query(request), store, limits)
