"""The triple store: a SPARQL 1.1 Protocol + Graph Store Protocol client, and the embedded
Oxigraph server."""

from service.rdf.oxigraph import (
    OxigraphProcess,
    OxigraphStartError,
    StoreSupervisor,
    find_oxigraph_binary,
)
from service.rdf.store import (
    AsyncTripleStore,
    StoreEndpoints,
    StoreError,
    StoreRejected,
    StoreTimeout,
    StoreUnavailable,
    TripleStore,
)

__all__ = [
    "AsyncTripleStore",
    "OxigraphProcess",
    "OxigraphStartError",
    "StoreEndpoints",
    "StoreError",
    "StoreRejected",
    "StoreTimeout",
    "StoreSupervisor",
    "StoreUnavailable",
    "TripleStore",
    "find_oxigraph_binary",
]
