"""`TripleStore` and `AsyncTripleStore` against a real Oxigraph, and `OxigraphProcess`."""

from __future__ import annotations

import asyncio
import socket
import sys
import threading
import uuid
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
import rdflib

from service.rdf import (
    AsyncTripleStore,
    OxigraphProcess,
    OxigraphStartError,
    StoreChild,
    StoreEndpoints,
    StoreRejected,
    StoreTimeout,
    StoreUnavailable,
    TripleStore,
    find_oxigraph_binary,
)
from service.rdf.store import TURTLE, _failure
from tests.rdf.conftest import free_port

EX = rdflib.Namespace("https://heritage.example/")


def new_graph() -> str:
    return f"urn:test:graph:{uuid.uuid4()}"


def nt(*objects: str) -> bytes:
    return "".join(f'<{EX}s> <{EX}p> "{value}" .\n' for value in objects).encode()


def values_in(graph: rdflib.Graph) -> set[str]:
    return {str(o) for o in graph.objects(EX.s, EX.p)}


# -- endpoints ------------------------------------------------------------------------------


def test_endpoints_follow_each_server_layout() -> None:
    assert StoreEndpoints.oxigraph("http://h:7878/") == StoreEndpoints(
        "http://h:7878/query", "http://h:7878/update", "http://h:7878/store"
    )
    fuseki = TripleStore.for_fuseki("http://h:3030/heritage")
    assert fuseki.endpoints == StoreEndpoints(
        "http://h:3030/heritage/query",
        "http://h:3030/heritage/update",
        "http://h:3030/heritage/data",
    )
    fuseki.close()
    with TripleStore.for_server("http://h:3030/ds/", "fuseki") as by_name:
        assert by_name.endpoints.gsp_url == "http://h:3030/ds/data"
    with pytest.raises(ValueError, match="unknown triple store backend"):
        StoreEndpoints.for_backend("virtuoso", "http://h")


# -- Graph Store Protocol -------------------------------------------------------------------


def test_put_then_get_returns_the_triples(store: TripleStore) -> None:
    graph = new_graph()
    store.put_graph(graph, nt("a", "b"))
    fetched = store.get_graph(graph)
    assert fetched is not None
    assert values_in(fetched) == {"a", "b"}
    assert str(fetched.identifier) == graph


def test_put_replaces_the_whole_graph(store: TripleStore) -> None:
    graph = new_graph()
    store.put_graph(graph, nt("old", "older"))
    store.put_graph(graph, nt("new"))
    fetched = store.get_graph(graph)
    assert fetched is not None and values_in(fetched) == {"new"}


def test_put_accepts_turtle(store: TripleStore) -> None:
    graph = new_graph()
    turtle = f'@prefix ex: <{EX}> .\nex:s ex:p "one", "two" .\n'.encode()
    store.put_graph(graph, turtle, "text/turtle")
    fetched = store.get_graph(graph)
    assert fetched is not None and values_in(fetched) == {"one", "two"}


def test_put_of_unparsable_data_is_rejected_and_keeps_the_old_graph(store: TripleStore) -> None:
    graph = new_graph()
    store.put_graph(graph, nt("kept"))
    with pytest.raises(StoreRejected) as rejected:
        store.put_graph(graph, nt("lost") + b"<broken> <triple\n")
    assert rejected.value.status_code == 400 and rejected.value.message
    fetched = store.get_graph(graph)
    assert fetched is not None and values_in(fetched) == {"kept"}


def test_readers_never_see_a_half_replaced_graph(store: TripleStore) -> None:
    """PUT is one transaction: a concurrent count sees all old or all new triples."""
    graph, size = new_graph(), 3000
    versions = [nt(*(f"{tag}{i}" for i in range(size))) for tag in ("a", "b")]
    store.put_graph(graph, versions[0])
    counts: set[int] = set()
    done = threading.Event()

    def count_continuously() -> None:
        while not done.is_set():
            rows = store.select(f"SELECT (COUNT(*) AS ?n) {{ GRAPH <{graph}> {{ ?s ?p ?o }} }}")
            counts.add(int(rows[0]["n"]["value"]))

    reader = threading.Thread(target=count_continuously)
    reader.start()
    try:
        for version in versions * 3:
            store.put_graph(graph, version)
    finally:
        done.set()
        reader.join()
    assert counts == {size}


def test_add_quads_writes_many_graphs_at_once(store: TripleStore) -> None:
    first, second = new_graph(), new_graph()
    store.put_graph(first, nt("already"))
    store.add_quads(
        f'<{EX}s> <{EX}p> "added" <{first}> .\n<{EX}s> <{EX}p> "new" <{second}> .\n'.encode()
    )
    first_graph, second_graph = store.get_graph(first), store.get_graph(second)
    assert first_graph is not None and values_in(first_graph) == {"already", "added"}
    assert second_graph is not None and values_in(second_graph) == {"new"}


def test_add_quads_of_unparsable_data_adds_nothing(store: TripleStore) -> None:
    graph = new_graph()
    with pytest.raises(StoreRejected):
        store.add_quads(f'<{EX}s> <{EX}p> "x" <{graph}> .\n<broken> .\n'.encode())
    assert store.get_graph(graph) is None


def test_delete_graph_reports_whether_it_existed(store: TripleStore) -> None:
    graph = new_graph()
    store.put_graph(graph, nt("x"))
    assert store.delete_graph(graph) is True
    assert store.delete_graph(graph) is False  # already gone: not an error
    assert store.get_graph(graph) is None


def test_get_of_a_missing_graph_is_none(store: TripleStore) -> None:
    assert store.get_graph(new_graph()) is None


# -- SPARQL ---------------------------------------------------------------------------------


def test_select_ask_and_update(store: TripleStore) -> None:
    graph = new_graph()
    store.update(f'INSERT DATA {{ GRAPH <{graph}> {{ <{EX}s> <{EX}p> "inserted" }} }}')
    rows = store.select(f"SELECT ?o WHERE {{ GRAPH <{graph}> {{ ?s ?p ?o }} }}")
    assert rows == [{"o": {"type": "literal", "value": "inserted"}}]
    assert store.ask(f"ASK {{ GRAPH <{graph}> {{ ?s ?p 'inserted' }} }}") is True
    assert store.ask(f"ASK {{ GRAPH <{graph}> {{ ?s ?p 'absent' }} }}") is False


def test_query_returns_the_requested_format(store: TripleStore) -> None:
    graph = new_graph()
    store.put_graph(graph, nt("v"))
    answer = store.query(f"SELECT ?o WHERE {{ GRAPH <{graph}> {{ ?s ?p ?o }} }}", "text/csv")
    assert answer.headers["content-type"].startswith("text/csv")
    assert answer.text.splitlines() == ["o", "v"]
    constructed = store.query(
        f"CONSTRUCT {{ ?s ?p ?o }} WHERE {{ GRAPH <{graph}> {{ ?s ?p ?o }} }}", TURTLE
    )
    assert values_in(rdflib.Graph().parse(data=constructed.text, format="turtle")) == {"v"}


def test_query_passes_the_dataset(store: TripleStore) -> None:
    first, second = new_graph(), new_graph()
    store.put_graph(first, nt("in-first"))
    store.put_graph(second, nt("in-second"))
    rows = store.select("SELECT ?o WHERE { ?s ?p ?o }", default_graph_uris=[first])
    assert [row["o"]["value"] for row in rows] == ["in-first"]
    rows = store.select(
        "SELECT ?g WHERE { GRAPH ?g { ?s ?p ?o } }", named_graph_uris=[first, second]
    )
    assert {row["g"]["value"] for row in rows} == {first, second}


def test_stream_query_reads_as_it_goes(store: TripleStore) -> None:
    with store.stream_query("SELECT ?n WHERE { VALUES ?n { 1 2 3 } }", "text/csv") as answer:
        body = b"".join(answer.iter_raw())
    assert body.split() == [b"n", b"1", b"2", b"3"]


def test_a_bad_query_is_rejected_with_the_server_message(store: TripleStore) -> None:
    with pytest.raises(StoreRejected) as rejected:
        store.query("SELECT ?s WHERE { ?s ?p }")
    assert rejected.value.status_code == 400
    assert "error at" in rejected.value.message
    with pytest.raises(StoreRejected), store.stream_query("SELEKT * {}"):
        pass


def test_ping(store: TripleStore) -> None:
    assert store.ping() is True


# -- an unreachable store -------------------------------------------------------------------


@pytest.fixture
def dead_store() -> Iterator[TripleStore]:
    with TripleStore.for_oxigraph(f"http://127.0.0.1:{free_port()}", timeout_seconds=2) as dead:
        yield dead


def test_a_dead_port_is_unavailable_not_rejected(dead_store: TripleStore) -> None:
    graph = new_graph()
    for call in (
        lambda: dead_store.put_graph(graph, nt("x")),
        lambda: dead_store.add_quads(b""),
        lambda: dead_store.get_graph(graph),
        lambda: dead_store.delete_graph(graph),
        lambda: dead_store.query("ASK {}"),
        lambda: dead_store.update("CLEAR ALL"),
    ):
        with pytest.raises(StoreUnavailable) as unavailable:
            call()
        assert not isinstance(unavailable.value, StoreTimeout)
        assert "cannot reach" in str(unavailable.value)
    assert dead_store.ping() is False


def test_a_silent_server_times_out() -> None:
    with socket.socket() as silent:  # accepts connections (backlog), never answers
        silent.bind(("127.0.0.1", 0))
        silent.listen()
        url = f"http://127.0.0.1:{silent.getsockname()[1]}"
        with (
            TripleStore.for_oxigraph(url, timeout_seconds=0.3) as slow,
            pytest.raises(StoreTimeout),
        ):
            slow.query("ASK {}")


def test_5xx_means_unavailable_and_4xx_rejected() -> None:
    failure = _failure(httpx.Response(503, text="overloaded"), "query")
    assert isinstance(failure, StoreUnavailable) and "overloaded" in str(failure)
    rejection = _failure(httpx.Response(415, text="no such format"), "put")
    assert isinstance(rejection, StoreRejected)
    assert (rejection.status_code, rejection.message) == (415, "no such format")


# -- async ----------------------------------------------------------------------------------


def test_async_store_queries(seeded: TripleStore, store_server: StoreChild) -> None:
    async def run() -> tuple[int, bool, bytes, bool]:
        store = AsyncTripleStore.for_oxigraph(store_server.url)
        try:
            rows = await store.select(
                "PREFIX ex: <https://heritage.example/> SELECT ?o WHERE { ?o a ex:Object }"
            )
            found = await store.ask("ASK { ?s ?p ?o }")
            async with store.stream_query("SELECT ?n { VALUES ?n {7} }", "text/csv") as answer:
                body = b"".join([chunk async for chunk in answer.aiter_raw()])
            return len(rows), found, body, await store.ping()
        finally:
            await store.aclose()

    count, found, body, alive = asyncio.run(run())
    assert count >= 250 and found and body.split() == [b"n", b"7"] and alive


def test_async_store_maps_errors_like_the_sync_one() -> None:
    async def run(store: AsyncTripleStore) -> None:
        try:
            await store.query("ASK {}")
        finally:
            await store.aclose()

    with pytest.raises(StoreUnavailable):
        asyncio.run(run(AsyncTripleStore.for_oxigraph(f"http://127.0.0.1:{free_port()}")))


def test_the_sync_store_lends_an_async_twin(store_server: StoreChild) -> None:
    store = TripleStore.for_oxigraph(store_server.url)

    async def run() -> bool:
        try:
            assert store.async_store is store.async_store
            assert store.async_store.endpoints == store.endpoints
            return await store.async_store.ask("ASK {}")
        finally:
            await store.aclose()

    assert asyncio.run(run()) is True


# -- the Oxigraph process -------------------------------------------------------------------


def test_the_binary_is_found_beside_python() -> None:
    assert Path(find_oxigraph_binary()).parent == Path(sys.executable).parent


def test_data_survives_a_restart(tmp_path: Path) -> None:
    location = tmp_path / "db"
    with OxigraphProcess(location) as first:
        assert first.port != 0 and first.url == f"http://127.0.0.1:{first.port}"
        with TripleStore.for_oxigraph(first.url) as store:
            store.put_graph("urn:test:kept", nt("durable"))
    assert not first.running
    with OxigraphProcess(location) as second, TripleStore.for_oxigraph(second.url) as store:
        kept = store.get_graph("urn:test:kept")
        assert kept is not None and values_in(kept) == {"durable"}


def test_stop_terminates_and_is_idempotent() -> None:
    process = OxigraphProcess(None).start()
    assert process.process is not None and process.running
    child = process.process
    process.stop()
    process.stop()
    assert not process.running and child.returncode is not None


def test_a_failed_start_reports_the_server_output(tmp_path: Path) -> None:
    """A second server on a directory in use (an orphan, say) fails on the database lock."""
    with (
        OxigraphProcess(tmp_path / "db") as first,
        pytest.raises(OxigraphStartError) as failed,
    ):
        OxigraphProcess(first.location, startup_timeout_seconds=10).start()
    assert "exited with status" in str(failed.value)
    assert "lock" in str(failed.value).lower()
    assert "serve --location" in str(failed.value)  # the command, then what it printed


def test_a_taken_port_fails_with_the_reason() -> None:
    with OxigraphProcess(None) as first, pytest.raises(OxigraphStartError) as failed:
        OxigraphProcess(None, port=first.port, startup_timeout_seconds=10).start()
    assert "in use" in str(failed.value).lower()


def test_the_command_line_carries_the_options(tmp_path: Path) -> None:
    process = OxigraphProcess(
        tmp_path, port=7000, timeout_seconds=2.5, union_default_graph=True, binary="/bin/ox"
    )
    assert process.command() == [
        "/bin/ox",
        "serve",
        "--location",
        str(tmp_path),
        "--bind",
        "127.0.0.1:7000",
        "--timeout-s",
        "3",
        "--union-default-graph",
    ]
