"""The demo collection, loaded into a running `heritage serve` and analysed by its worker:
every object's and scan's graph is in the triple store whole, triple for triple what the
API's Turtle shows (derived files, derivations and their time-spans included)."""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import pytest

from service.cli import main
from tests.support.graphs import graph_counts
from tests.support.serve import Serve, wait_for

LIMIT = 4


@pytest.fixture(scope="module")
def serve(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Serve]:
    tmp = tmp_path_factory.mktemp("demo-graphs")
    # small analyses: the graphs are the point here, not the pictures
    running = Serve(
        tmp / "data",
        tmp / "serve.log",
        HERITAGE_ANALYSIS_TARGET_FACES="4000",
        HERITAGE_ANALYSIS_VIEWPOINTS="30",
    )
    try:
        yield running
    finally:
        running.stop()


def _analysed(serve: Serve) -> bool:
    scans = httpx.get(f"{serve.url}/scans", params={"limit": 100}, timeout=10).json()["items"]
    states = [
        httpx.get(f"{serve.url}/scans/{scan['id']}/analysis", timeout=10).json()["status"]
        for scan in scans
    ]
    assert "failed" not in states
    return len(states) == LIMIT and all(state == "ready" for state in states)


def _outbox_empty(serve: Serve) -> bool:
    outbox = httpx.get(f"{serve.url}/health", timeout=10).json()["graph_outbox"]
    assert outbox["dead"] == 0, outbox
    return bool(outbox["pending"] == 0)


@pytest.mark.slow
def test_every_demo_graph_is_in_the_store_whole(
    serve: Serve, capsys: pytest.CaptureFixture[str]
) -> None:
    key = serve.key("curator")["Authorization"].removeprefix("Bearer ")
    code = main(["demo", "--no-progress", "--url", serve.url, "--key", key, "--limit", str(LIMIT)])
    assert code == 0, capsys.readouterr().err
    wait_for(lambda: _analysed(serve), timeout=300, interval=1, what="the demo's analyses")
    wait_for(lambda: _outbox_empty(serve), timeout=120, interval=1, what="an empty outbox")
    # HERITAGE_BASE_IRI unset: the IRIs name the server's own host and port
    counts = graph_counts(serve.url, f"{serve.url}/")
    assert {c.kind for c in counts} == {"object", "scan"}
    assert len(counts) == 2 * LIMIT
    for count in counts:
        assert count.store == count.api, count
    # a scan's graph carries its derived files: far more than the upload alone
    assert min(c.api for c in counts if c.kind == "scan") > 40
