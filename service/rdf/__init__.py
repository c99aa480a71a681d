"""The triple store: a SPARQL 1.1 Protocol + Graph Store Protocol client, the embedded store
(Oxigraph's engine on a private Unix socket), ``oxigraph serve`` as a child, and a supervisor
that restarts either.

Names are imported on first use: the embedded store's program
(``python -m service.rdf.store_server``) then starts without the client's httpx and rdflib,
which took 340 ms of its 400 ms of imports, time a recycled store is not answering.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

_HOMES = {
    "AsyncTripleStore": "service.rdf.store",
    "EmbeddedStoreProcess": "service.rdf.embedded",
    "OxigraphProcess": "service.rdf.oxigraph",
    "OxigraphStartError": "service.rdf.oxigraph",
    "StoreChild": "service.rdf.child",
    "StoreEndpoints": "service.rdf.endpoints",
    "StoreError": "service.rdf.store",
    "StoreRejected": "service.rdf.store",
    "StoreStartError": "service.rdf.child",
    "StoreSupervisor": "service.rdf.supervisor",
    "StoreTimeout": "service.rdf.store",
    "StoreUnavailable": "service.rdf.store",
    "TripleStore": "service.rdf.store",
    "find_oxigraph_binary": "service.rdf.oxigraph",
}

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
assert set(__all__) == set(_HOMES)  # one list for the type checker, one for the imports

if TYPE_CHECKING:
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


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(home), name)
