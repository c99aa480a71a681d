"""One client for a SPARQL 1.1 Protocol + Graph Store Protocol server (Oxigraph or Fuseki).

The API and the workers share it. Every failure is one of two kinds, so a caller can tell
"retry later" from "fix the request":

- `StoreUnavailable`: the server could not be reached, did not answer in time
  (`StoreTimeout`), or failed (5xx);
- `StoreRejected`: the server refused the request (4xx); ``message`` is its own explanation.

`TripleStore` is synchronous (workers, thread-pool routes); `AsyncTripleStore` serves the
``/sparql`` proxy, which streams answers through without a thread per request.
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Iterable, Iterator
from contextlib import asynccontextmanager, contextmanager
from types import TracebackType
from typing import Any, Self

import httpx
import rdflib

from service.rdf.endpoints import FORM, StoreEndpoints, query_form

N_TRIPLES = "application/n-triples"
N_QUADS = "application/n-quads"
TURTLE = "text/turtle"
SPARQL_RESULTS_JSON = "application/sparql-results+json"

DEFAULT_TIMEOUT_SECONDS = 30.0
CONNECT_TIMEOUT_SECONDS = 5.0
PING_TIMEOUT_SECONDS = 2.0
MAX_MESSAGE_CHARS = 1000

# The server streams bytes through unchanged; compressing them on loopback only costs CPU and
# would hide the format from the proxy's row counting.
DEFAULT_HEADERS = {"Accept-Encoding": "identity"}


class StoreError(Exception):
    """A request to the triple store failed."""


class StoreUnavailable(StoreError):
    """The store is unreachable, too slow, or failing (5xx): retrying later may succeed."""


class StoreTimeout(StoreUnavailable):
    """The store did not answer within the timeout."""


class StoreRejected(StoreError):
    """The store refused the request (4xx), e.g. a SPARQL syntax error.

    Parameters
    ----------
    status_code
        The HTTP status the store answered with.
    message
        The store's explanation, as plain text.
    """

    def __init__(self, status_code: int, message: str) -> None:
        super().__init__(f"HTTP {status_code}: {message}")
        self.status_code = status_code
        self.message = message


def _urls(endpoints: StoreEndpoints) -> tuple[str, str, str]:
    return endpoints.query_url, endpoints.update_url, endpoints.gsp_url


def _message(text: str) -> str:
    text = text.strip() or "(no message)"
    return text if len(text) <= MAX_MESSAGE_CHARS else text[:MAX_MESSAGE_CHARS] + "…"


def _failure(response: httpx.Response, what: str) -> StoreError:
    """The error for a non-2xx answer whose body has been read."""
    message = _message(response.text)
    if response.status_code >= 500:
        return StoreUnavailable(
            f"{what}: the store failed (HTTP {response.status_code}): {message}"
        )
    return StoreRejected(response.status_code, message)


def _transport_failure(exc: httpx.TransportError, what: str, url: str) -> StoreUnavailable:
    if isinstance(exc, httpx.TimeoutException):
        return StoreTimeout(f"{what}: no answer from {url} in time ({type(exc).__name__})")
    return StoreUnavailable(f"{what}: cannot reach {url}: {type(exc).__name__}: {exc}")


def _timeout(seconds: float | None) -> httpx.Timeout:
    if seconds is None:
        return httpx.Timeout(None, connect=CONNECT_TIMEOUT_SECONDS)
    return httpx.Timeout(seconds, connect=min(CONNECT_TIMEOUT_SECONDS, seconds))


def _select_bindings(response: httpx.Response) -> list[dict[str, Any]]:
    try:
        bindings: list[dict[str, Any]] = response.json()["results"]["bindings"]
    except (ValueError, KeyError, TypeError) as exc:
        raise StoreUnavailable(f"the store sent no SPARQL JSON bindings: {exc}") from exc
    return bindings


def _ask_boolean(response: httpx.Response) -> bool:
    try:
        value = response.json()["boolean"]
    except (ValueError, KeyError, TypeError) as exc:
        raise StoreUnavailable(f"the store sent no SPARQL JSON boolean: {exc}") from exc
    return bool(value)


class TripleStore:
    """A synchronous, thread-safe client with a connection pool.

    Parameters
    ----------
    query_url, update_url, gsp_url
        The SPARQL query, SPARQL update and Graph Store Protocol endpoints.
    timeout_seconds
        Default time allowed for one request, connect included (``None``: no limit).
    max_connections
        Size of the connection pool.
    auth
        Credentials for a server that wants them (Fuseki with a password), as ``httpx`` takes.
    socket_path
        A Unix socket every request goes through (the embedded store), instead of TCP.

    Examples
    --------
    >>> store = TripleStore.for_oxigraph("http://127.0.0.1:7878")  # doctest: +SKIP
    >>> store.put_graph("https://example.org/scan/1", b"<a:s> <a:p> <a:o> .\\n")  # doctest: +SKIP
    >>> store.ask("ASK { GRAPH ?g { ?s ?p ?o } }")  # doctest: +SKIP
    True
    """

    def __init__(
        self,
        query_url: str,
        update_url: str,
        gsp_url: str,
        *,
        timeout_seconds: float | None = DEFAULT_TIMEOUT_SECONDS,
        max_connections: int = 16,
        auth: httpx.Auth | tuple[str, str] | None = None,
        socket_path: str | None = None,
    ) -> None:
        self.endpoints = StoreEndpoints(query_url, update_url, gsp_url, socket_path)
        self.timeout_seconds = timeout_seconds
        self.max_connections = max_connections
        self._auth = auth
        self._client = httpx.Client(
            timeout=_timeout(timeout_seconds),
            limits=httpx.Limits(
                max_connections=max_connections, max_keepalive_connections=max_connections
            ),
            headers=DEFAULT_HEADERS,
            auth=auth,
            transport=httpx.HTTPTransport(uds=socket_path) if socket_path else None,
        )
        self._async_store: AsyncTripleStore | None = None
        self.bulk_load_without_transaction = False  # the server takes ?no_transaction

    @classmethod
    def for_oxigraph(cls, base_url: str, **options: Any) -> Self:
        """A client of ``oxigraph serve`` or the embedded store at ``base_url`` (an HTTP URL or
        ``unix:/path/to/store.sock``)."""
        endpoints = StoreEndpoints.oxigraph(base_url)
        store = cls(*_urls(endpoints), socket_path=endpoints.socket_path, **options)
        store.bulk_load_without_transaction = True
        return store

    @classmethod
    def for_fuseki(cls, dataset_url: str, **options: Any) -> Self:
        """A client of one Fuseki dataset (``/query``, ``/update``, ``/data``)."""
        endpoints = StoreEndpoints.fuseki(dataset_url)
        return cls(*_urls(endpoints), socket_path=endpoints.socket_path, **options)

    @classmethod
    def for_server(cls, url: str, backend: str = "oxigraph", **options: Any) -> Self:
        """A client of ``url``, an Oxigraph base URL or a Fuseki dataset URL (``backend``)."""
        endpoints = StoreEndpoints.for_backend(backend, url)
        return cls(*_urls(endpoints), socket_path=endpoints.socket_path, **options)

    @property
    def async_store(self) -> AsyncTripleStore:
        """An `AsyncTripleStore` on the same endpoints, made on first use.

        Make it inside the event loop that will use it: an async pool belongs to one loop.
        """
        if self._async_store is None:
            self._async_store = AsyncTripleStore(
                self.endpoints.query_url,
                self.endpoints.update_url,
                self.endpoints.gsp_url,
                timeout_seconds=self.timeout_seconds,
                max_connections=self.max_connections,
                auth=self._auth,
                socket_path=self.endpoints.socket_path,
            )
        return self._async_store

    # -- Graph Store Protocol ---------------------------------------------------------------

    def put_graph(
        self,
        graph_iri: str,
        data: bytes,
        media_type: str = N_TRIPLES,
        *,
        timeout_seconds: float | None = None,
    ) -> None:
        """Replace the named graph ``graph_iri`` with ``data``, in one transaction.

        One HTTP PUT: readers see the old graph or the new one, never a mix, and data the
        server cannot parse leaves the old graph as it was (`StoreRejected`).

        Parameters
        ----------
        graph_iri
            The absolute IRI of the graph.
        data
            The triples, serialised as ``media_type`` (N-Triples, Turtle, RDF/XML, ...).
        timeout_seconds
            Time allowed for this request, when a large graph needs more than the default.
        """
        self._send(
            "PUT",
            self.endpoints.gsp_url,
            f"put graph <{graph_iri}>",
            params={"graph": graph_iri},
            content=data,
            headers={"Content-Type": media_type},
            timeout_seconds=timeout_seconds,
        )

    def add_quads(
        self,
        nquads: bytes,
        media_type: str = N_QUADS,
        *,
        bulk: bool = False,
        timeout_seconds: float | None = None,
    ) -> None:
        """Add quads (each naming its graph) to the dataset, in one request.

        For writing many new graphs at once: one transaction on Oxigraph, so data the server
        cannot parse adds nothing (`StoreRejected`). Triples join what their graphs hold;
        use `put_graph` to replace a graph.

        Parameters
        ----------
        nquads
            The quads, as ``media_type``: N-Quads (or TriG).
        bulk
            Oxigraph only: load without a transaction (~1.5x faster; a failure may leave part
            of the batch, which the caller must then replace, e.g. by replaying its outbox).
        timeout_seconds
            Time allowed for this request, when a large batch needs more than the default.
        """
        self._send(
            "POST",
            self.endpoints.gsp_url,
            "add quads",
            params={"no_transaction": ""} if bulk and self.bulk_load_without_transaction else None,
            content=nquads,
            headers={"Content-Type": media_type},
            timeout_seconds=timeout_seconds,
        )

    def delete_graph(self, graph_iri: str) -> bool:
        """Delete the named graph; ``False`` when it did not exist (not an error)."""
        try:
            self._send(
                "DELETE",
                self.endpoints.gsp_url,
                f"delete graph <{graph_iri}>",
                params={"graph": graph_iri},
            )
        except StoreRejected as exc:
            if exc.status_code == 404:
                return False
            raise
        return True

    def get_graph(self, graph_iri: str) -> rdflib.Graph | None:
        """The triples of the named graph, or ``None`` when there is no such graph."""
        try:
            response = self._send(
                "GET",
                self.endpoints.gsp_url,
                f"get graph <{graph_iri}>",
                params={"graph": graph_iri},
                headers={"Accept": N_TRIPLES},
            )
        except StoreRejected as exc:
            if exc.status_code == 404:
                return None
            raise
        graph = rdflib.Graph(identifier=rdflib.URIRef(graph_iri))
        graph.parse(data=response.content, format="nt")
        return graph

    # -- SPARQL -----------------------------------------------------------------------------

    def query(
        self,
        sparql: str,
        accept: str = SPARQL_RESULTS_JSON,
        *,
        default_graph_uris: Iterable[str] = (),
        named_graph_uris: Iterable[str] = (),
        timeout_seconds: float | None = None,
    ) -> httpx.Response:
        """Run a query and return the whole (2xx) answer, in the ``accept`` format."""
        return self._send(
            "POST",
            self.endpoints.query_url,
            "query",
            content=query_form(sparql, default_graph_uris, named_graph_uris),
            headers={"Accept": accept, "Content-Type": FORM},
            timeout_seconds=timeout_seconds,
        )

    @contextmanager
    def stream_query(
        self,
        sparql: str,
        accept: str = SPARQL_RESULTS_JSON,
        *,
        default_graph_uris: Iterable[str] = (),
        named_graph_uris: Iterable[str] = (),
        timeout_seconds: float | None = None,
    ) -> Iterator[httpx.Response]:
        """Run a query; the answer's body is read as the caller iterates it."""
        request = self._client.build_request(
            "POST",
            self.endpoints.query_url,
            content=query_form(sparql, default_graph_uris, named_graph_uris),
            headers={"Accept": accept, "Content-Type": FORM},
            timeout=self._request_timeout(timeout_seconds),
        )
        try:
            response = self._client.send(request, stream=True)
        except httpx.TransportError as exc:
            raise _transport_failure(exc, "query", self.endpoints.query_url) from exc
        try:
            if not response.is_success:
                response.read()
                raise _failure(response, "query")
            yield response
        finally:
            response.close()

    def select(self, sparql: str, **options: Any) -> list[dict[str, Any]]:
        """The bindings of a SELECT query, parsed from SPARQL JSON: one dict per row."""
        return _select_bindings(self.query(sparql, SPARQL_RESULTS_JSON, **options))

    def ask(self, sparql: str, **options: Any) -> bool:
        """The answer of an ASK query."""
        return _ask_boolean(self.query(sparql, SPARQL_RESULTS_JSON, **options))

    def update(self, sparql: str, *, timeout_seconds: float | None = None) -> None:
        """Run a SPARQL Update (one transaction on Oxigraph and Fuseki)."""
        self._send(
            "POST",
            self.endpoints.update_url,
            "update",
            data={"update": sparql},
            timeout_seconds=timeout_seconds,
        )

    def ping(self) -> bool:
        """Whether the store answers a trivial query now."""
        try:
            return self.ask("ASK {}", timeout_seconds=PING_TIMEOUT_SECONDS) is True
        except StoreError:
            return False

    # -- lifecycle --------------------------------------------------------------------------

    def close(self) -> None:
        """Close the synchronous pool (see `aclose` for the asynchronous one)."""
        self._client.close()

    async def aclose(self) -> None:
        """Close both pools; call it from the event loop that used `async_store`."""
        self.close()
        if self._async_store is not None:
            await self._async_store.aclose()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    def _request_timeout(self, seconds: float | None) -> httpx.Timeout:
        return self._client.timeout if seconds is None else _timeout(seconds)

    def _send(
        self,
        method: str,
        url: str,
        what: str,
        *,
        timeout_seconds: float | None = None,
        **request: Any,
    ) -> httpx.Response:
        try:
            response = self._client.request(
                method, url, timeout=self._request_timeout(timeout_seconds), **request
            )
        except httpx.TransportError as exc:
            raise _transport_failure(exc, what, url) from exc
        if not response.is_success:
            raise _failure(response, what)
        return response

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.endpoints.query_url!r})"


class AsyncTripleStore:
    """The asynchronous twin of `TripleStore` for SPARQL queries and updates.

    Parameters are those of `TripleStore`. Use it from one event loop only.
    """

    def __init__(
        self,
        query_url: str,
        update_url: str,
        gsp_url: str,
        *,
        timeout_seconds: float | None = DEFAULT_TIMEOUT_SECONDS,
        max_connections: int = 16,
        auth: httpx.Auth | tuple[str, str] | None = None,
        socket_path: str | None = None,
    ) -> None:
        self.endpoints = StoreEndpoints(query_url, update_url, gsp_url, socket_path)
        self._client = httpx.AsyncClient(
            timeout=_timeout(timeout_seconds),
            limits=httpx.Limits(
                max_connections=max_connections, max_keepalive_connections=max_connections
            ),
            headers=DEFAULT_HEADERS,
            auth=auth,
            transport=httpx.AsyncHTTPTransport(uds=socket_path) if socket_path else None,
        )

    @classmethod
    def for_oxigraph(cls, base_url: str, **options: Any) -> Self:
        """A client of ``oxigraph serve`` listening at ``base_url``."""
        endpoints = StoreEndpoints.oxigraph(base_url)
        return cls(*_urls(endpoints), socket_path=endpoints.socket_path, **options)

    @classmethod
    def for_fuseki(cls, dataset_url: str, **options: Any) -> Self:
        """A client of one Fuseki dataset (``/query``, ``/update``, ``/data``)."""
        endpoints = StoreEndpoints.fuseki(dataset_url)
        return cls(*_urls(endpoints), socket_path=endpoints.socket_path, **options)

    @classmethod
    def for_server(cls, url: str, backend: str = "oxigraph", **options: Any) -> Self:
        """A client of ``url``, an Oxigraph base URL or a Fuseki dataset URL (``backend``)."""
        endpoints = StoreEndpoints.for_backend(backend, url)
        return cls(*_urls(endpoints), socket_path=endpoints.socket_path, **options)

    async def open_query(
        self,
        sparql: str,
        accept: str = SPARQL_RESULTS_JSON,
        *,
        default_graph_uris: Iterable[str] = (),
        named_graph_uris: Iterable[str] = (),
        timeout_seconds: float | None = None,
    ) -> httpx.Response:
        """Send a query and return the 2xx answer with its body still unread.

        The caller reads it (``aiter_raw``) and must ``await response.aclose()``.
        """
        request = self._client.build_request(
            "POST",
            self.endpoints.query_url,
            content=query_form(sparql, default_graph_uris, named_graph_uris),
            headers={"Accept": accept, "Content-Type": FORM},
            timeout=self._request_timeout(timeout_seconds),
        )
        try:
            response = await self._client.send(request, stream=True)
        except httpx.TransportError as exc:
            raise _transport_failure(exc, "query", self.endpoints.query_url) from exc
        if response.is_success:
            return response
        try:
            await response.aread()
        except httpx.TransportError as exc:
            raise _transport_failure(exc, "query", self.endpoints.query_url) from exc
        finally:
            await response.aclose()
        raise _failure(response, "query")

    @asynccontextmanager
    async def stream_query(
        self, sparql: str, accept: str = SPARQL_RESULTS_JSON, **options: Any
    ) -> AsyncIterator[httpx.Response]:
        """`open_query` as a context manager that closes the answer."""
        response = await self.open_query(sparql, accept, **options)
        try:
            yield response
        finally:
            await response.aclose()

    async def query(
        self, sparql: str, accept: str = SPARQL_RESULTS_JSON, **options: Any
    ) -> httpx.Response:
        """Run a query and return the whole (2xx) answer."""
        async with self.stream_query(sparql, accept, **options) as response:
            try:
                await response.aread()
            except httpx.TransportError as exc:
                raise _transport_failure(exc, "query", self.endpoints.query_url) from exc
            return response

    async def select(self, sparql: str, **options: Any) -> list[dict[str, Any]]:
        """The bindings of a SELECT query, parsed from SPARQL JSON: one dict per row."""
        return _select_bindings(await self.query(sparql, SPARQL_RESULTS_JSON, **options))

    async def ask(self, sparql: str, **options: Any) -> bool:
        """The answer of an ASK query."""
        return _ask_boolean(await self.query(sparql, SPARQL_RESULTS_JSON, **options))

    async def update(self, sparql: str, *, timeout_seconds: float | None = None) -> None:
        """Run a SPARQL Update."""
        url = self.endpoints.update_url
        try:
            response = await self._client.post(
                url,
                data={"update": sparql},
                timeout=self._request_timeout(timeout_seconds),
            )
        except httpx.TransportError as exc:
            raise _transport_failure(exc, "update", url) from exc
        if not response.is_success:
            raise _failure(response, "update")

    async def ping(self) -> bool:
        """Whether the store answers a trivial query now."""
        try:
            return await self.ask("ASK {}", timeout_seconds=PING_TIMEOUT_SECONDS) is True
        except StoreError:
            return False

    async def aclose(self) -> None:
        """Close the connection pool."""
        await self._client.aclose()

    def _request_timeout(self, seconds: float | None) -> httpx.Timeout:
        return self._client.timeout if seconds is None else _timeout(seconds)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.endpoints.query_url!r})"
