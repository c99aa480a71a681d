"""The store is supervised: killed, it comes back at the same address with its data,
and the service is told so it can replay what it could not write meanwhile."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest

from service.rdf import StoreSupervisor, TripleStore
from tests.rdf.conftest import STORE_SERVERS
from tests.support.serve import wait_for

GRAPH = "https://heritage.example/graph/kept"
TRIPLE = b'<https://heritage.example/a> <https://heritage.example/p> "kept" .\n'


@pytest.mark.parametrize("kind", list(STORE_SERVERS))
def test_a_killed_store_is_restarted_at_its_address_with_its_data(
    tmp_path: Path, kind: str
) -> None:
    calls: list[float] = []
    oxigraph = STORE_SERVERS[kind](tmp_path / "db", log_path=tmp_path / "store.log").start()
    supervisor = StoreSupervisor(
        oxigraph, on_restart=lambda: calls.append(time.monotonic()), check_seconds=0.1
    ).start()
    store = TripleStore.for_oxigraph(oxigraph.url)
    try:
        url, first_pid = oxigraph.url, oxigraph.process.pid  # type: ignore[union-attr]
        store.put_graph(GRAPH, TRIPLE)
        os.kill(first_pid, signal.SIGKILL)
        killed_at = time.monotonic()
        wait_for(lambda: calls, timeout=30, what="the restart")
        assert supervisor.restarts == 1
        assert oxigraph.url == url and oxigraph.process.pid != first_pid  # type: ignore[union-attr]
        assert calls[0] - killed_at < 10
        graph = store.get_graph(GRAPH)
        assert graph is not None and len(graph) == 1  # on disk: nothing lost
        # stopping the supervisor first: a stopped store is not brought back
        supervisor.stop()
        oxigraph.stop()
        time.sleep(0.3)
        assert supervisor.restarts == 1 and not oxigraph.running
    finally:
        supervisor.stop()
        store.close()
        oxigraph.stop()
