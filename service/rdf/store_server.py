"""The embedded triple store of ``heritage serve``: Oxigraph's engine (pyoxigraph) behind the
part of ``oxigraph serve``'s HTTP API the service uses, on a Unix socket.

Why not ``oxigraph serve`` itself: it has no authentication, so on a shared machine anyone
who reaches its loopback port can write into the collection's graphs, and what they write
shows on the public ``/sparql``. A Unix socket in a directory of mode 0700 is reachable by the
service's own user only, and there is no TCP port at all.

Run as ``python -m service.rdf.store_server --socket PATH [--location DIR]``. Endpoints:

- ``/query`` (GET, POST form or ``application/sparql-query``): SELECT/ASK answers as SPARQL
  JSON, XML, CSV or TSV; CONSTRUCT/DESCRIBE as any RDF format Oxigraph writes. Answers are
  streamed; a client that goes away stops the evaluation at its next row.
- ``/update`` (POST form or ``application/sparql-update``): one transaction.
- ``/store`` (Graph Store Protocol, ``?graph=IRI``): GET, PUT (replace in one transaction),
  POST (add; without ``graph``, N-Quads or TriG name their own graphs), DELETE.
- ``/datasets/NAME/...``: the same, for each ``--dataset NAME`` (the collection as an
  audience may see it: docs/access.md).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import ctypes
import faulthandler
import logging
import os
import signal
import socket
import stat
import threading
import time
from collections.abc import AsyncIterator, Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, cast
from urllib.parse import parse_qsl

import pyoxigraph as ox
from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import PlainTextResponse, Response, StreamingResponse
from starlette.routing import Mount, Route
from starlette.types import Receive, Scope, Send

from service.rdf.endpoints import DATASETS_PATH

log = logging.getLogger(__name__)

_malloc_trim: Callable[[int], int] | None
try:  # glibc: hand freed heap pages back after each query (see `_give_back_memory`)
    _malloc_trim = ctypes.CDLL("libc.so.6").malloc_trim
except (OSError, AttributeError):
    _malloc_trim = None

# Evaluating threads; a query whose reader stalls holds one until the deadline.
_QUERY_THREADS = ThreadPoolExecutor(max_workers=32, thread_name_prefix="store-query")
CHUNKS_IN_FLIGHT = 16  # written ahead of a slow reader; bounds the memory of one answer
CHUNK_BYTES = 64 * 1024
CHUNK_SECONDS = 0.05  # rows that trickle in are still passed on
PUT_TIMEOUT = 1.0  # how often a blocked writer looks whether its reader went away


class Cancelled(Exception):
    """The reader went away or the deadline passed: stop evaluating."""


@dataclass(frozen=True)
class _Whole:
    """An answer that ended within its first chunk: sent as one plain response."""

    data: bytes


class AnswerCut(Exception):
    """An answer stopped before its end; raised into the server to abort the transfer."""


@dataclass(frozen=True)
class ServerOptions:
    union_default_graph: bool = False
    timeout_seconds: float | None = None


# -- requests -------------------------------------------------------------------------------


def _media_type(header: str | None) -> str:
    return (header or "").split(";", 1)[0].strip().lower()


async def _operation(request: Request, field: str, direct_type: str) -> dict[str, list[str]]:
    """The fields of a protocol request: from the URL, a form body, or a direct body."""
    fields: dict[str, list[str]] = {}
    for key, value in request.query_params.multi_items():
        fields.setdefault(key, []).append(value)
    if request.method == "POST":
        body = (await request.body()).decode("utf-8")
        kind = _media_type(request.headers.get("content-type"))
        if kind == direct_type:
            fields[field] = [body]
        else:
            for key, value in parse_qsl(body, keep_blank_values=True):
                fields.setdefault(key, []).append(value)
    return fields


def _accepted(header: str | None) -> list[str]:
    """Media types of an ``Accept`` header, most wanted first (q=0 dropped)."""
    ranked: list[tuple[float, int, str]] = []
    for position, item in enumerate((header or "*/*").split(",")):
        media_type, *parameters = (part.strip() for part in item.split(";"))
        weight = 1.0
        for parameter in parameters:
            name, _, value = parameter.partition("=")
            if name.strip() == "q":
                with contextlib.suppress(ValueError):
                    weight = float(value)
        if media_type and weight > 0:
            ranked.append((-weight, position, media_type.lower()))
    return [media_type for _, _, media_type in sorted(ranked)]


def _negotiate(header: str | None, parse: Any, default: Any) -> Any | None:
    for media_type in _accepted(header):
        if media_type in ("*/*", "application/*", "text/*"):
            return default
        with contextlib.suppress(ValueError):
            found = parse(media_type)
            if found is not None:
                return found
    return None


def _graph(fields: dict[str, list[str]]) -> ox.NamedNode | ox.DefaultGraph:
    if "default" in fields:
        return ox.DefaultGraph()
    graphs = fields.get("graph") or []
    if len(graphs) != 1:
        raise ValueError("give exactly one ?graph=IRI (or ?default)")
    return ox.NamedNode(graphs[0])


def _text(status: int, message: str) -> PlainTextResponse:
    return PlainTextResponse(message, status_code=status)


# -- streamed answers ------------------------------------------------------------------------


class _Pipe:
    """Bytes from the evaluating thread to the event loop, a few chunks ahead at most.

    The thread's writes fail (`Cancelled`) once the reader has gone or the deadline passed,
    which ends the evaluation: pyoxigraph evaluates lazily, row by row, as it serialises.
    """

    def __init__(self, loop: asyncio.AbstractEventLoop, deadline: float | None) -> None:
        self._loop = loop
        self._queue: asyncio.Queue[bytes | _Whole | BaseException | None] = asyncio.Queue(
            CHUNKS_IN_FLIGHT
        )
        self._sent_any = False
        self._deadline = deadline
        self._buffer = bytearray()
        self._sent_at = time.monotonic()
        self.cancelled = threading.Event()
        self.media_type = "application/octet-stream"  # set by the writer before it writes

    # the writer side (any thread) -- a binary file object for pyoxigraph's serialisers.
    # pyoxigraph writes a few bytes at a time; each hand-over to the loop costs a thread
    # round trip, so they are gathered into chunks (a small answer is one).
    def write(self, data: bytes) -> int:
        if self.cancelled.is_set():
            raise Cancelled("the reader went away")
        self._buffer += data
        now = time.monotonic()
        if len(self._buffer) >= CHUNK_BYTES or now - self._sent_at >= CHUNK_SECONDS:
            self._send_buffer()
        return len(data)

    def flush(self) -> None:
        pass

    def finish(self, outcome: BaseException | None = None) -> None:
        """The end of the answer, or what stopped it (past the deadline too)."""
        with contextlib.suppress(Cancelled):
            if outcome is None and not self._sent_any:
                self._put(_Whole(bytes(self._buffer)), past_deadline=True)
                return
            if outcome is None and self._buffer:
                self._send_buffer(past_deadline=True)
            self._put(outcome, past_deadline=True)

    def _send_buffer(self, past_deadline: bool = False) -> None:
        chunk, self._buffer = bytes(self._buffer), bytearray()
        self._put(chunk, past_deadline)
        self._sent_at = time.monotonic()

    def _put(
        self, item: bytes | _Whole | BaseException | None, past_deadline: bool = False
    ) -> None:
        self._sent_any = True
        future = asyncio.run_coroutine_threadsafe(self._queue.put(item), self._loop)
        while True:
            if self.cancelled.is_set():
                future.cancel()
                raise Cancelled("the reader went away")
            if (
                not past_deadline
                and self._deadline is not None
                and time.monotonic() > self._deadline
            ):
                future.cancel()
                raise Cancelled("past the query deadline")
            try:
                future.result(PUT_TIMEOUT)
                return
            except TimeoutError:
                continue

    # the reader side (the event loop)
    async def get(self) -> bytes | _Whole | BaseException | None:
        return await self._queue.get()


async def _streamed(produce: Any, timeout_seconds: float | None) -> Response:
    """Run ``produce(pipe)`` in a thread and stream what it writes.

    The status is chosen once the first bytes (or the end, or an error) arrive, so a query
    that fails before its first row still gets its 4xx.
    """
    loop = asyncio.get_running_loop()
    deadline = time.monotonic() + timeout_seconds if timeout_seconds else None
    pipe = _Pipe(loop, deadline)

    def run() -> None:
        outcome: BaseException | None = None
        try:
            produce(pipe)
        except BaseException as exc:  # handed to the reader (its frames stay in this thread)
            outcome = exc.with_traceback(None)
        pipe.finish(outcome)  # ignored when the reader has gone
        _give_back_memory()  # once the reader has the answer: it takes a millisecond or more

    # a pool thread: starting a thread per query cost 0.2-1 ms of a 1 ms answer
    loop.run_in_executor(_QUERY_THREADS, run)
    try:
        first = await asyncio.wait_for(pipe.get(), timeout_seconds)
    except TimeoutError:
        pipe.cancelled.set()
        return _text(503, f"query timed out after {timeout_seconds} s")
    if isinstance(first, BaseException):
        return _failure(first)
    if isinstance(first, _Whole):
        return Response(first.data, media_type=pipe.media_type)

    async def body() -> AsyncIterator[bytes]:
        item: bytes | _Whole | BaseException | None = first
        while isinstance(item, bytes):
            yield item
            item = await pipe.get()
        if item is not None and not isinstance(item, _Whole):
            # Cut short (the deadline, a failure mid-way): abort the transfer, so the client
            # sees an incomplete answer as an error, never as a complete shorter one.
            raise AnswerCut(str(item)) from item

    return _PipedResponse(pipe, body())


class _PipedResponse(StreamingResponse):
    """A streamed answer that stops its writer when it ends, however it ends.

    On a client's disconnect Starlette cancels the sending task and leaves the body's
    generator suspended, to be closed whenever it is collected; until then the writer would
    hold its query and evaluate on as the send buffers drain.
    """

    def __init__(self, pipe: _Pipe, content: AsyncIterator[bytes]) -> None:
        super().__init__(content, media_type=pipe.media_type)
        self._pipe = pipe

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        try:
            await super().__call__(scope, receive, send)
        finally:
            self._pipe.cancelled.set()


def _give_back_memory() -> None:
    """Return the freed heap to the system: glibc keeps it resident after a large query.
    Measured once, while cut answers still leaked their results: RSS 291 MB without it, 120 MB
    with it, after the same attacks; with one malloc arena (`EmbeddedStoreProcess`) the RSS
    is back at its start."""
    if _malloc_trim is not None:
        _malloc_trim(0)


def _failure(exc: BaseException) -> PlainTextResponse:
    if isinstance(exc, NotAcceptable):
        return _text(406, str(exc))
    if isinstance(exc, SyntaxError | ValueError):
        return _text(400, str(exc))
    return _text(500, f"{type(exc).__name__}: {exc}")


# -- endpoints -------------------------------------------------------------------------------


def _results_format(results: Any, accept: str | None) -> Any:
    if isinstance(results, ox.QueryTriples):
        return _negotiate(accept, ox.RdfFormat.from_media_type, ox.RdfFormat.N_TRIPLES)
    return _negotiate(accept, ox.QueryResultsFormat.from_media_type, ox.QueryResultsFormat.JSON)


class NotAcceptable(ValueError):
    """No format of the client's ``Accept`` can carry this kind of answer."""


async def query_endpoint(request: Request) -> Response:
    store: ox.Store = request.app.state.store
    options: ServerOptions = request.app.state.options
    fields = await _operation(request, "query", "application/sparql-query")
    queries = fields.get("query") or []
    if len(queries) != 1:
        return _text(400, "give exactly one query")
    arguments: dict[str, Any] = {}
    try:
        if fields.get("default-graph-uri"):
            arguments["default_graph"] = [ox.NamedNode(g) for g in fields["default-graph-uri"]]
        elif options.union_default_graph or "union-default-graph" in fields:
            arguments["use_default_graph_as_union"] = True
        if fields.get("named-graph-uri"):
            arguments["named_graphs"] = [ox.NamedNode(g) for g in fields["named-graph-uri"]]
    except ValueError as exc:
        return _failure(exc)
    accept = request.headers.get("accept")

    def produce(pipe: _Pipe) -> None:
        # pyoxigraph's results belong to the thread that made them: query, write and drop
        # them here. Dropped on another thread (by a traceback that reached the reader), they
        # are never freed: 50 MB a cut answer to a 1 MB VALUES query, measured.
        results = store.query(queries[0], **arguments)
        try:
            answer_format = _results_format(results, accept)
            if answer_format is None:
                raise NotAcceptable(f"no acceptable format among {accept!r}")
            pipe.media_type = answer_format.media_type
            results.serialize(cast(IO[bytes], pipe), answer_format)
        finally:
            del results

    return await _streamed(produce, options.timeout_seconds)


async def update_endpoint(request: Request) -> Response:
    if request.method != "POST":
        return _text(405, "updates are POSTed")
    store: ox.Store = request.app.state.store
    fields = await _operation(request, "update", "application/sparql-update")
    updates = fields.get("update") or []
    if len(updates) != 1:
        return _text(400, "give exactly one update")
    try:
        await asyncio.to_thread(store.update, updates[0])
    except (SyntaxError, ValueError, OSError) as exc:
        return _failure(exc)
    return Response(status_code=204)


def _rdf_format(request: Request) -> ox.RdfFormat:
    content_type = request.headers.get("content-type")
    rdf_format = ox.RdfFormat.from_media_type(_media_type(content_type) or "")
    if rdf_format is None:
        raise ValueError(f"unsupported content type {content_type!r}")
    return rdf_format


def _parse(body: bytes, rdf_format: ox.RdfFormat) -> list[Any]:
    """The triples (or quads) of a request body."""
    return list(ox.parse(body, rdf_format))


def _triples(items: Iterable[Any]) -> list[ox.Triple]:
    return [item.triple if isinstance(item, ox.Quad) else item for item in items]


def _replace(store: ox.Store, graph: ox.NamedNode, triples: list[ox.Triple]) -> None:
    """The graph's content replaced in one update, hence one transaction: readers see the
    old graph or the new one."""
    data = ox.serialize(triples, format=ox.RdfFormat.N_TRIPLES) or b""
    store.update(
        f"DROP SILENT GRAPH {graph} ; CREATE SILENT GRAPH {graph} ; "
        f"INSERT DATA {{ GRAPH {graph} {{ {data.decode('utf-8')} }} }}"
    )


async def store_endpoint(request: Request) -> Response:
    store: ox.Store = request.app.state.store
    fields = {key: request.query_params.getlist(key) for key in request.query_params}
    try:
        if request.method == "POST" and "graph" not in fields and "default" not in fields:
            # Parsed and written in Rust: through Python objects a 100,000-object import ran
            # at 880 records/s against 1,060 into `oxigraph serve`.
            body, rdf_format = await request.body(), _rdf_format(request)
            load = store.bulk_load if "no_transaction" in fields else store.load
            await asyncio.to_thread(load, body, rdf_format)
            return Response(status_code=204)
        graph = _graph(fields)
        if request.method == "GET":
            return await _get_graph(store, graph, request.headers.get("accept"))
        if request.method == "DELETE":
            if isinstance(graph, ox.NamedNode) and not store.contains_named_graph(graph):
                return _text(404, f"no graph {graph}")
            await asyncio.to_thread(store.remove_graph, graph)
            return Response(status_code=204)
        body, rdf_format = await request.body(), _rdf_format(request)
        if request.method == "POST":  # added to the graph, in one transaction
            await asyncio.to_thread(store.load, body, rdf_format, to_graph=graph)
            return Response(status_code=204)
        triples = _triples(_parse(body, rdf_format))
        if request.method == "PUT":
            if not isinstance(graph, ox.NamedNode):
                return _text(400, "PUT replaces a named graph: give ?graph=IRI")
            existed = store.contains_named_graph(graph)
            await asyncio.to_thread(_replace, store, graph, triples)
            return Response(status_code=204 if existed else 201)

    except (SyntaxError, ValueError, OSError) as exc:
        return _failure(exc)
    return _text(405, f"{request.method} is not a Graph Store Protocol method here")


async def _get_graph(
    store: ox.Store, graph: ox.NamedNode | ox.DefaultGraph, accept: str | None
) -> Response:
    if isinstance(graph, ox.NamedNode) and not store.contains_named_graph(graph):
        return _text(404, f"no graph {graph}")
    rdf_format = _negotiate(accept, ox.RdfFormat.from_media_type, ox.RdfFormat.N_TRIPLES)
    if rdf_format is None or rdf_format.supports_datasets:
        return _text(406, f"no acceptable graph format among {accept!r}")

    def serialised() -> bytes:
        quads = store.quads_for_pattern(None, None, None, graph)
        return ox.serialize(_triples(quads), format=rdf_format) or b""

    return Response(await asyncio.to_thread(serialised), media_type=rdf_format.media_type)


def create_store_app(
    store: ox.Store,
    options: ServerOptions | None = None,
    datasets: dict[str, ox.Store] | None = None,
) -> Starlette:
    """The ASGI app over ``store``; each of ``datasets`` answers the same endpoints under
    ``/datasets/<name>`` (the collection as one audience may see it: a store of its own, so
    no query over it can reach what the audience may not see)."""
    mounts = [
        Mount(f"{DATASETS_PATH}/{name}", app=create_store_app(dataset, options))
        for name, dataset in (datasets or {}).items()
    ]
    app = Starlette(
        routes=[
            Route("/query", query_endpoint, methods=["GET", "POST"]),
            Route("/update", update_endpoint, methods=["POST"]),
            Route("/store", store_endpoint, methods=["GET", "PUT", "POST", "DELETE"]),
            *mounts,
        ]
    )
    app.state.store = store
    app.state.options = options or ServerOptions()
    return app


# -- the program -----------------------------------------------------------------------------


def bind_private_socket(path: Path) -> socket.socket:
    """A listening Unix socket at ``path``, in a directory nobody else may enter.

    Raises
    ------
    PermissionError
        When the directory is open to its group or others: the socket would be too.
    """
    mode = stat.S_IMODE(path.parent.stat().st_mode)
    if mode & 0o077:
        raise PermissionError(
            f"{path.parent} has mode {mode:o}: the store's socket needs a directory only its "
            "owner may enter (0700)"
        )
    with contextlib.suppress(FileNotFoundError):
        path.unlink()  # left by a killed predecessor
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    previous = os.umask(0o177)  # the socket is created 0600, never wider
    try:
        listener.bind(str(path))
    finally:
        os.umask(previous)
    listener.listen(128)
    return listener


def main(argv: list[str] | None = None) -> int:
    import uvicorn

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--socket", type=Path, required=True, help="the Unix socket to bind")
    parser.add_argument("--location", type=Path, help="database directory (default: memory)")
    parser.add_argument("--union-default-graph", action="store_true")
    parser.add_argument("--timeout-s", type=float, help="stop answering a query after this")
    parser.add_argument(
        "--dataset",
        action="append",
        default=[],
        help="also hold this dataset, under /datasets/NAME (its data beside --location's, in "
        "LOCATION-NAME); repeatable",
    )
    parser.add_argument(
        "--flush-seconds",
        type=float,
        default=FLUSH_SECONDS,
        help="write the stores' in-memory buffers to disk this often (0: never)",
    )
    args = parser.parse_args(argv)
    faulthandler.register(signal.SIGUSR1, all_threads=True)  # `kill -USR1`: where is it stuck?
    store = ox.Store(str(args.location)) if args.location else ox.Store()
    datasets = {
        name: ox.Store(str(dataset_location(args.location, name))) if args.location else ox.Store()
        for name in args.dataset
    }
    options = ServerOptions(args.union_default_graph, args.timeout_s)
    app = create_store_app(store, options, datasets)
    if args.location and args.flush_seconds > 0:
        stores = (store, *datasets.values())
        threading.Thread(
            target=_flush_every, args=(stores, args.flush_seconds), daemon=True
        ).start()
    listener = bind_private_socket(args.socket)
    print(f"Listening for requests at unix:{args.socket}", flush=True)
    # uvicorn re-raises the SIGTERM it stopped on; under the default handler the process
    # would die before the flush below (as `heritage serve` did before its cleanup)
    signal.signal(signal.SIGTERM, _exit_on_signal)
    try:
        uvicorn.run(
            app, fd=listener.fileno(), log_level="warning", access_log=False, lifespan="off"
        )
    finally:
        for held in (store, *datasets.values()):
            held.flush()
    return 0


#: RocksDB keeps each write in memory tables until it flushes them, which it does only when
#: they are full: graphs replaced at a few a second grew the store's memory by 1.4 MiB a
#: minute for the whole 30-minute soak, and past 1.6 GiB in a test that wrote faster (it
#: fell again at RocksDB's own flush). Flushing every 30 s kept that test at 140 MiB.
FLUSH_SECONDS = 30.0


def _flush_every(stores: Iterable[ox.Store], seconds: float) -> None:
    while True:
        time.sleep(seconds)
        for held in stores:
            try:
                held.flush()
            except OSError:  # a full or read-only disk: the writes fail and say so
                log.warning("flushing the store failed", exc_info=True)


def dataset_location(location: Path, name: str) -> Path:
    """Where a dataset's data lies: beside the main store's, ``LOCATION-NAME``."""
    return location.with_name(f"{location.name}-{name}")


def _exit_on_signal(signum: int, frame: object) -> None:
    raise SystemExit(128 + signum)


if __name__ == "__main__":
    raise SystemExit(main())
