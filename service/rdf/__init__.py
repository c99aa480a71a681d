"""The triple store: a SPARQL 1.1 Protocol + Graph Store Protocol client, the embedded store
(Oxigraph's engine on a private Unix socket), ``oxigraph serve`` as a child, and a supervisor
that restarts either."""

from service.rdf.child import StoreChild, StoreStartError
from service.rdf.embedded import EmbeddedStoreProcess
from service.rdf.endpoints import StoreEndpoints
from service.rdf.oxigraph import OxigraphProcess, OxigraphStartError, find_oxigraph_binary
from service.rdf.store import (
    AsyncTripleStore,
    StoreError,
    StoreRejected,
    StoreTimeout,
    StoreUnavailable,
    TripleStore,
)
from service.rdf.supervisor import StoreSupervisor

__all__ = [
    "AsyncTripleStore",
    "EmbeddedStoreProcess",
    "OxigraphProcess",
    "OxigraphStartError",
    "StoreChild",
    "StoreEndpoints",
    "StoreError",
    "StoreRejected",
    "StoreStartError",
    "StoreSupervisor",
    "StoreTimeout",
    "StoreUnavailable",
    "TripleStore",
    "find_oxigraph_binary",
]
