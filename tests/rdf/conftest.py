"""Fixtures: a real store server of each kind (the embedded one, ``oxigraph serve``), seeded
with object graphs, and the ``/sparql`` router on a minimal app served by a real uvicorn in a
background thread."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import AsyncIterator, Callable, Iterator
from contextlib import asynccontextmanager, contextmanager
from types import SimpleNamespace
from typing import Any

import pytest
import uvicorn
from fastapi import FastAPI

from service.errors import install_problem_handlers
from service.rdf import EmbeddedStoreProcess, OxigraphProcess, StoreChild, TripleStore
from service.sparql.routes import router as sparql_router

EX = "https://heritage.example/"
OBJECT_COUNT = 250
PREFIXES = f"PREFIX ex: <{EX}> PREFIX rdfs: <http://www.w3.org/2000/01/rdf-schema#>\n"


def object_iri(index: int) -> str:
    return f"{EX}object/{index}"


def graph_iri(index: int) -> str:
    return f"{EX}graph/object/{index}"


def object_triples(index: int) -> bytes:
    """Four triples describing one scanned object, as N-Triples."""
    subject = f"<{object_iri(index)}>"
    return (
        f"{subject} <http://www.w3.org/1999/02/22-rdf-syntax-ns#type> <{EX}Object> .\n"
        f'{subject} <http://www.w3.org/2000/01/rdf-schema#label> "Capital {index}"@en .\n'
        f'{subject} <{EX}material> "{"limestone" if index % 2 else "marble"}" .\n'
        f'{subject} <{EX}index> "{index}"^^<http://www.w3.org/2001/XMLSchema#integer> .\n'
    ).encode()


def seed_objects(store: TripleStore, count: int = OBJECT_COUNT) -> None:
    for index in range(count):
        store.put_graph(graph_iri(index), object_triples(index))


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
        return port


STORE_SERVERS: dict[str, type[StoreChild]] = {
    "embedded": EmbeddedStoreProcess,  # what `heritage serve` runs
    "oxigraph": OxigraphProcess,  # what docker-compose runs
}


@pytest.fixture(scope="session", params=list(STORE_SERVERS))
def store_server(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[StoreChild]:
    """One real store server of each kind for the session; a query without GRAPH sees every
    graph. Every test on it runs against both."""
    location = tmp_path_factory.mktemp(request.param) / "db"
    server = STORE_SERVERS[request.param](location, timeout_seconds=30, union_default_graph=True)
    with server as process:
        yield process


@pytest.fixture(scope="session")
def store(store_server: StoreChild) -> Iterator[TripleStore]:
    with TripleStore.for_oxigraph(store_server.url) as triple_store:
        yield triple_store


@pytest.fixture(scope="session")
def seeded(store: TripleStore) -> TripleStore:
    """The store with `OBJECT_COUNT` objects, one named graph each."""
    seed_objects(store)
    return store


class LiveServer:
    """An app served by a real uvicorn on a free port, in a background thread."""

    def __init__(self, app: FastAPI) -> None:
        self.app = app
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        config = uvicorn.Config(app, host="127.0.0.1", port=self.port, log_level="warning")
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(target=self.server.run, name="uvicorn", daemon=True)

    def __enter__(self) -> LiveServer:
        self.thread.start()
        deadline = time.monotonic() + 30
        while not self.server.started:
            if not self.thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError(f"uvicorn did not start on {self.url}")
            time.sleep(0.02)
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.server.should_exit = True
        self.thread.join(30)

    @property
    def sparql_url(self) -> str:
        return f"{self.url}/sparql"


def sparql_app(store_url: str | None, **settings: Any) -> FastAPI:
    """The router on a minimal app, wired the way `service.app` wires it."""

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        app.state.triple_store = TripleStore.for_oxigraph(store_url) if store_url else None
        # one dataset answers every caller: these tests are about the protocol, not access
        store = app.state.triple_store
        app.state.sparql_datasets = {level: store for level in (0, 1, 2)} if store else None
        try:
            yield
        finally:
            if app.state.triple_store is not None:
                await app.state.triple_store.aclose()

    app = FastAPI(lifespan=lifespan)
    app.state.settings = SimpleNamespace(**settings)
    install_problem_handlers(app)
    app.include_router(sparql_router)
    return app


@contextmanager
def serve(store_url: str | None, **settings: Any) -> Iterator[LiveServer]:
    with LiveServer(sparql_app(store_url, **settings)) as live:
        yield live


@pytest.fixture(scope="session")
def sparql_server(seeded: TripleStore, store_server: StoreChild) -> Iterator[LiveServer]:
    """``/sparql`` in front of the seeded store, with the default limits."""
    with serve(store_server.url) as live:
        yield live


@pytest.fixture
def limits(sparql_server: LiveServer) -> Iterator[Callable[..., None]]:
    """Set ``sparql_*`` settings of the running server for one test."""
    settings = sparql_server.app.state.settings
    saved = dict(vars(settings))

    def override(**values: Any) -> None:
        for name, value in values.items():
            setattr(settings, name, value)

    yield override
    vars(settings).clear()
    vars(settings).update(saved)
