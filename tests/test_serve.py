"""`heritage serve` as a user runs it: real HTTP, a real child worker, a restart."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
from SPARQLWrapper import JSON, SPARQLWrapper

from tests.support.real_data import LAURANA
from tests.support.serve import REPO_ROOT, Serve, cpu_seconds, store_pid, wait_for


def _scan(serve: Serve, scan_id: str) -> dict:  # type: ignore[type-arg]
    return httpx.get(f"{serve.url}/scans/{scan_id}", timeout=5).json()


@pytest.mark.slow
def test_upload_ingest_ready_over_real_http(tmp_path: Path) -> None:
    serve = Serve(tmp_path / "data", tmp_path / "serve.log")
    try:
        curator = serve.key("curator")
        with open(LAURANA, "rb") as f:
            response = httpx.post(
                f"{serve.url}/scans",
                headers=curator,
                timeout=30,
                files={"file": ("laurana.ply", f, "application/octet-stream")},
            )
        assert response.status_code == 201, response.text
        scan_id = response.json()["id"]
        wait_for(lambda: _scan(serve, scan_id)["status"] != "pending", timeout=60, what="ingest")
        scan = _scan(serve, scan_id)
        assert scan["status"] == "ready", scan
        assert (scan["vertex_count"], scan["face_count"]) == (25_160, 50_000)
        original = httpx.get(f"{serve.url}/scans/{scan_id}/file", timeout=30)
        assert original.content == LAURANA.read_bytes()
        assert (tmp_path / "data" / "heritage.sqlite3").is_file()  # the embedded default
        assert (tmp_path / "data" / "oxigraph").is_dir()  # and its triple store
        # A researcher's SPARQL client against the running service finds the scan.
        sparql = SPARQLWrapper(f"{serve.url}/sparql")
        sparql.setQuery(
            "PREFIX crmdig: <http://www.cidoc-crm.org/extensions/crmdig/> "
            # the IRIs name the server's own --host and --port (HERITAGE_BASE_IRI unset)
            f"ASK {{ <{serve.url}/scans/{scan_id}> a crmdig:D9_Data_Object }}"
        )
        sparql.setReturnFormat(JSON)
        assert sparql.query().convert()["boolean"] is True
        # The operator's commands find the embedded store (a Unix socket) by themselves.
        assert "HERITAGE_SPARQL_URL" not in serve.env
        rebuild = subprocess.run(
            [sys.executable, "-m", "service.cli", "rdf", "rebuild"],
            env=serve.env,
            cwd=REPO_ROOT,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert rebuild.returncode == 0, rebuild.stdout + rebuild.stderr
        assert "0 refused" in rebuild.stdout
        assert (tmp_path / "data" / "store.address").read_text().startswith("unix:/")
    finally:
        serve.stop()
    assert not (tmp_path / "data" / "store.address").exists()


@pytest.mark.slow
def test_queued_jobs_survive_a_restart(tmp_path: Path) -> None:
    data = tmp_path / "data"
    first = Serve(data, tmp_path / "serve.log", HERITAGE_EMBEDDED_WORKER="false")
    try:
        curator = first.key("curator")
        response = httpx.post(
            f"{first.url}/scans",
            headers=curator,
            timeout=30,
            files={"file": ("laurana.ply", LAURANA.read_bytes())},
        )
        assert response.status_code == 201
        scan_id = response.json()["id"]
        assert _scan(first, scan_id)["status"] == "pending"  # no worker yet
    finally:
        first.stop()
    second = Serve(data, tmp_path / "serve.log")
    try:
        wait_for(
            lambda: _scan(second, scan_id)["status"] == "ready",
            timeout=60,
            what="the queued ingest after restart",
        )
    finally:
        second.stop()
    assert second.process.returncode is not None


@pytest.mark.slow
def test_the_embedded_store_comes_back_and_takes_what_was_written_meanwhile(
    tmp_path: Path,
) -> None:
    from tests.service.test_objects import buck_record

    data = tmp_path / "data"
    serve = Serve(data, tmp_path / "serve.log", HERITAGE_EMBEDDED_WORKER="false")
    try:
        curator = serve.key("curator")
        first = store_pid(data)
        os.kill(first, signal.SIGKILL)
        created = httpx.post(
            f"{serve.url}/objects", headers=curator, json=buck_record(), timeout=30
        )
        assert created.status_code == 201, created.text
        iri = created.json()["iri"]

        def in_store() -> bool:
            answer = httpx.post(
                f"{serve.url}/sparql",
                data={"query": f"ASK {{ GRAPH <{iri}> {{ ?s ?p ?o }} }}"},
                headers={"Accept": "application/sparql-results+json"},
                timeout=5,
            )
            return answer.status_code == 200 and answer.json()["boolean"] is True

        wait_for(in_store, timeout=30, what="the object's graph after the store's restart")
        assert store_pid(data) != first
        assert "the triple store exited" in serve.log_path.read_text()
    finally:
        serve.stop()


@pytest.mark.slow
def test_a_query_past_its_deadline_stops_inside_the_store(tmp_path: Path) -> None:
    """Oxigraph runs a large VALUES join on for minutes after the client has gone (measured:
    a second of CPU per second); past the deadline the service recycles the store, which is
    then idle and answers a normal query."""
    from tests.rdf.test_sparql_endpoint import UNCANCELLABLE

    data = tmp_path / "data"
    serve = Serve(
        data,
        tmp_path / "serve.log",
        HERITAGE_EMBEDDED_WORKER="false",
        HERITAGE_SPARQL_TIMEOUT_SECONDS="2",
    )
    try:
        busy = store_pid(data)
        answer = httpx.get(f"{serve.url}/sparql", params={"query": UNCANCELLABLE}, timeout=30)
        assert answer.status_code == 504, answer.text
        assert answer.json()["type"].endswith("/query-timeout")

        def idle_store() -> bool:
            try:
                pid = store_pid(data)
                before = cpu_seconds(pid)
                time.sleep(0.3)
                return pid != busy and cpu_seconds(pid) - before < 0.05
            except (LookupError, FileNotFoundError):
                return False

        # (the 2 s and 100 ms targets are measured in bench/bench_sparql_abuse.py)
        wait_for(idle_store, timeout=10, what="an idle store after the 504")
        normal = httpx.get(f"{serve.url}/sparql", params={"query": "ASK { ?s ?p ?o }"}, timeout=10)
        assert normal.status_code == 200
    finally:
        serve.stop()


def _queues_of_workers(serve_pid: int) -> list[str]:
    """The --queues of each worker `heritage serve` started (its direct children)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if int(stat[1]) == serve_pid and b"worker" in argv and b"--queues" in argv:
            found.append(argv[argv.index(b"--queues") + 1].decode())
    return sorted(found)


@pytest.mark.slow
def test_an_upload_is_ingested_while_the_analysis_queue_is_busy(tmp_path: Path) -> None:
    """Embedded mode runs ingest apart: a small upload is ready while a large scan's analysis
    (the default after every ingest) still runs on the other worker."""
    from synthetic import MouldingSpec, generate_moulding

    large = generate_moulding(
        MouldingSpec(pattern="egg-and-dart", repeats=6, target_vertices=150_000, seed=4)
    ).save(tmp_path, "large")["mesh"]
    serve = Serve(tmp_path / "data", tmp_path / "serve.log")
    try:
        assert _queues_of_workers(serve.process.pid) == [
            "analysis,fabrication,similarity",
            "ingest",
        ]
        curator = serve.key("curator")

        def upload(path: Path) -> str:
            response = httpx.post(
                f"{serve.url}/scans",
                headers=curator,
                timeout=30,
                files={"file": (path.name, path.read_bytes())},
            )
            assert response.status_code == 201, response.text
            return str(response.json()["id"])

        busy = upload(large)
        wait_for(lambda: _scan(serve, busy)["status"] == "ready", timeout=120, what="ingest")

        def analysing() -> bool:
            status = httpx.get(f"{serve.url}/scans/{busy}/analysis", timeout=5).json()["status"]
            return status in ("running", "pending")

        assert analysing()
        small = upload(LAURANA)
        wait_for(lambda: _scan(serve, small)["status"] != "pending", timeout=120, what="ingest")
        assert _scan(serve, small)["status"] == "ready"
        assert analysing(), "the small upload waited for the large scan's analysis"
    finally:
        serve.stop()
