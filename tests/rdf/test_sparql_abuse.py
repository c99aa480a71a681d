"""/sparql cannot be turned against its own machine: SERVICE is refused before the store sees
it (no request leaves, proved by a listener), and anonymous clients cannot run more than
their share of queries at once."""

from __future__ import annotations

import asyncio
import contextlib
import socket
import threading
from collections.abc import Iterator

import httpx
import pytest

from service.rdf import OxigraphProcess, StoreChild, StoreError, TripleStore
from service.sparql.gate import QueryGate, TooManyQueries
from service.sparql.lexer import keywords, nesting_depth, reaches_out
from tests.rdf.conftest import LiveServer, serve
from tests.rdf.test_sparql_endpoint import UNCANCELLABLE, problem


class Listener:
    """A TCP listener on loopback that counts the connections it is sent."""

    def __init__(self) -> None:
        self.socket = socket.create_server(("127.0.0.1", 0))
        self.socket.settimeout(0.2)
        self.url = f"http://127.0.0.1:{self.socket.getsockname()[1]}/sparql"
        self.connections = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._accept, daemon=True)
        self._thread.start()

    def _accept(self) -> None:
        while not self._stop.is_set():
            try:
                connection, _ = self.socket.accept()
            except TimeoutError:
                continue
            self.connections += 1
            connection.close()

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        self.socket.close()


@pytest.fixture
def listener() -> Iterator[Listener]:
    target = Listener()
    yield target
    target.close()


def federated(url: str) -> list[str]:
    """Ways of writing a SERVICE call to ``url``."""
    return [
        f"SELECT * WHERE {{ SERVICE <{url}> {{ ?s ?p ?o }} }}",
        f"select * where {{ service silent <{url}> {{ ?s ?p ?o }} }}",
        f"SELECT * WHERE {{ OPTIONAL {{ SERVICE<{url}>{{?s ?p ?o}} }} }}",
        f"SELECT * WHERE {{ # a comment\n SeRvIcE\n<{url}> {{ ?s ?p ?o }} }}",
        f"SELECT * WHERE {{ \\u0053ERVICE <{url}> {{ ?s ?p ?o }} }}",  # a codepoint escape
        f"SELECT * WHERE {{ VALUES ?e {{ <{url}> }} SERVICE ?e {{ ?s ?p ?o }} }}",
        f"ASK {{ SERVICE <{url}> {{ ?s ?p ?o }} }}",
        f"CONSTRUCT {{ ?s ?p ?o }} WHERE {{ SERVICE <{url}> {{ ?s ?p ?o }} }}",
    ]


def test_the_lexer_tells_the_keyword_from_strings_iris_names_and_comments() -> None:
    for query in federated("http://127.0.0.1:9/"):
        assert reaches_out(query) == "SERVICE", query
    innocent = [
        'SELECT * WHERE { ?s ?p "SERVICE <http://x/>" }',
        "SELECT * WHERE { ?s ?p '''a\nSERVICE <http://x/> { }''' }",
        "SELECT * WHERE { ?s <http://x/SERVICE> ?o } # SERVICE <http://x/>",
        "PREFIX ex: <http://x/> SELECT ?service WHERE { ?service ex:SERVICE ?o }",
        "SELECT * WHERE { ?s ?p ?o FILTER(?o<?s && ?s>?o) }",
    ]
    for query in innocent:
        assert reaches_out(query) is None, query
    assert keywords("PREFIX ex: <http://x/> SELECT ?a WHERE { ?a a ex:B }") == [
        "PREFIX",
        "SELECT",
        "WHERE",
        "A",
    ]


def test_service_is_refused_and_no_request_leaves(
    sparql_server: LiveServer, listener: Listener, store_server: StoreChild
) -> None:
    for query in federated(listener.url):
        answer = httpx.post(sparql_server.sparql_url, data={"query": query}, timeout=10)
        body = problem(answer, 400, "federated-query")
        assert "SERVICE" in body["detail"], query
    assert listener.connections == 0
    # the store itself, asked directly, does contact it: the refusal is what protects it
    with (
        TripleStore.for_oxigraph(store_server.url, timeout_seconds=10) as direct,
        contextlib.suppress(StoreError),
    ):
        direct.query(federated(listener.url)[0])
    assert listener.connections >= 1
    # a query that only mentions the word runs
    mention = 'SELECT * WHERE { ?s ?p "SERVICE" } LIMIT 1'
    assert httpx.post(sparql_server.sparql_url, data={"query": mention}).status_code == 200


def test_the_gate_counts_per_client_and_in_all() -> None:
    gate = QueryGate(per_client=2, total=3)
    first, second = gate.enter("10.0.0.1"), gate.enter("10.0.0.1")
    with pytest.raises(TooManyQueries) as refused:
        gate.enter("10.0.0.1")
    assert refused.value.headers["Retry-After"]
    third = gate.enter("10.0.0.2")
    with pytest.raises(TooManyQueries):
        gate.enter("10.0.0.3")  # three anonymous queries run already
    keyed = gate.enter(None)  # a caller with a key is not counted
    first.release()
    first.release()  # idempotent: the count goes down once
    assert gate.running("10.0.0.1") == 1 and gate.running() == 2
    for slot in (second, third, keyed):
        slot.release()
    assert gate.running() == 0


def test_past_the_per_client_cap_is_429_and_slots_come_back(
    tmp_path_factory: pytest.TempPathFactory,
) -> None:
    """Two slow queries from one address run; the third gets a 429 with Retry-After at once;
    after they end (by the deadline, 504) the address may query again."""
    with (
        OxigraphProcess(tmp_path_factory.mktemp("gate") / "db", timeout_seconds=30) as oxigraph,
        serve(oxigraph.url, sparql_timeout_seconds=2, sparql_anonymous_per_client=2) as live,
    ):

        async def run() -> list[httpx.Response]:
            async with httpx.AsyncClient(timeout=30) as http:
                slow = [
                    asyncio.create_task(http.get(live.sparql_url, params={"query": UNCANCELLABLE}))
                    for _ in range(2)
                ]
                for _ in range(200):  # until both hold their slots (the gate is in-process)
                    gate = getattr(live.app.state, "sparql_gate", None)
                    if gate is not None and gate.running() == 2:
                        break
                    await asyncio.sleep(0.01)
                third = await http.get(live.sparql_url, params={"query": "ASK {}"})
                return [third, *await asyncio.gather(*slow)]

        third, *slow = asyncio.run(run())
        problem(third, 429, "too-many-queries")
        assert third.headers["Retry-After"]
        assert [answer.status_code for answer in slow] == [504, 504]
        assert live.app.state.sparql_gate.running() == 0
        after = httpx.get(live.sparql_url, params={"query": "ASK {}"}, timeout=10)
        assert after.status_code == 200


def test_deep_nesting_is_refused_before_it_reaches_the_store(
    sparql_server: LiveServer, store_server: StoreChild
) -> None:
    """1,000 nested groups kill Oxigraph 0.5.13 (stack overflow): never send it one."""
    deep = "SELECT * WHERE " + "{ " * 1000 + "?s ?p ?o " + "} " * 1000
    body = problem(httpx.post(sparql_server.sparql_url, data={"query": deep}), 400, "invalid-query")
    assert body["depth"] == 1000 and body["max_depth"] == 64
    assert store_server.running
    brackets_in_a_string = 'SELECT * WHERE { ?s ?p "' + "{" * 1000 + '" }'
    assert nesting_depth(brackets_in_a_string) == 1
    fine = "SELECT * WHERE " + "{ " * 20 + "?s ?p ?o " + "} " * 20 + " LIMIT 1"
    assert httpx.post(sparql_server.sparql_url, data={"query": fine}).status_code == 200
