"""Where a triple store takes queries, updates and Graph Store Protocol requests.

A store is addressed by an HTTP base URL, or by ``unix:/path/to/store.sock`` for the embedded
store of ``heritage serve``, which listens on a Unix socket in a directory only the service's
user may enter (no TCP port anyone on the machine could write to).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from urllib.parse import urlencode

FORM = "application/x-www-form-urlencoded"
UNIX_SCHEME = "unix:"
# The authority of requests sent over a Unix socket: any name does, the socket decides.
SOCKET_BASE_URL = "http://heritage-store"
#: where the embedded store answers for each further dataset: ``/datasets/<name>/query``...
DATASETS_PATH = "/datasets"


def split_store_url(url: str) -> tuple[str, str | None]:
    """``(HTTP base URL, Unix socket path or None)`` of a store address. A socket's name ends
    in ``.sock``; a path after it names a dataset the server holds beside its main one.

    Examples
    --------
    >>> split_store_url("unix:/run/heritage/store.sock")
    ('http://heritage-store', '/run/heritage/store.sock')
    >>> split_store_url("unix:/run/heritage/store.sock/datasets/public")
    ('http://heritage-store/datasets/public', '/run/heritage/store.sock')
    >>> split_store_url("http://127.0.0.1:7878/")
    ('http://127.0.0.1:7878', None)
    """
    if url.startswith(UNIX_SCHEME):
        path = url.removeprefix(UNIX_SCHEME)
        if not path.startswith("/"):
            raise ValueError(f"a store socket must be an absolute path: {url!r}")
        socket_path, sock, dataset = path.partition(".sock/")
        if sock:
            return f"{SOCKET_BASE_URL}/{dataset.strip('/')}", socket_path + ".sock"
        return SOCKET_BASE_URL, path
    return url.rstrip("/"), None


def socket_url(path: str) -> str:
    """The store address of a Unix socket: ``unix:/abs/path``."""
    return f"{UNIX_SCHEME}{path}"


@dataclass(frozen=True)
class StoreEndpoints:
    """Where a server takes queries, updates and Graph Store Protocol requests.

    ``socket_path``, when set, is the Unix socket every request goes through (the URLs then
    only name the paths).
    """

    query_url: str
    update_url: str
    gsp_url: str
    socket_path: str | None = None

    @classmethod
    def oxigraph(cls, base_url: str) -> StoreEndpoints:
        """Endpoints of an Oxigraph-style server at ``base_url`` (``oxigraph serve`` or the
        embedded store, ``unix:/path``): ``/query``, ``/update``, ``/store``."""
        base, socket_path = split_store_url(base_url)
        return cls(f"{base}/query", f"{base}/update", f"{base}/store", socket_path)

    @classmethod
    def fuseki(cls, dataset_url: str) -> StoreEndpoints:
        """Endpoints of one Fuseki dataset, e.g. ``http://host:3030/heritage``."""
        base = dataset_url.rstrip("/")
        return cls(f"{base}/query", f"{base}/update", f"{base}/data")

    @classmethod
    def for_backend(cls, backend: str, url: str) -> StoreEndpoints:
        """Endpoints of ``url`` laid out as ``backend``: ``"oxigraph"`` or ``"fuseki"``."""
        if backend == "oxigraph":
            return cls.oxigraph(url)
        if backend == "fuseki":
            return cls.fuseki(url)
        raise ValueError(f"unknown triple store backend {backend!r}: use 'oxigraph' or 'fuseki'")


def query_form(
    sparql: str, default_graph_uris: Iterable[str] = (), named_graph_uris: Iterable[str] = ()
) -> bytes:
    """The ``application/x-www-form-urlencoded`` body of a SPARQL query request.

    Always POST: a query of any length fits, and no proxy logs it in a URL.
    """
    fields = [("query", sparql)]
    fields += [("default-graph-uri", uri) for uri in default_graph_uris]
    fields += [("named-graph-uri", uri) for uri in named_graph_uris]
    return urlencode(fields).encode()
