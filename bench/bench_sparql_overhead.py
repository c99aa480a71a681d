"""What the ``/sparql`` proxy costs over asking Oxigraph directly.

Seeds a real Oxigraph with N objects (one named graph each), serves the router with a real
uvicorn in its own process, and times the same queries (POST form, keep-alive) against
Oxigraph's ``/query`` and through ``/sparql``, one client, sequentially.

    python bench/bench_sparql_overhead.py [--objects 2000] [--repeat 200]

Prints a table and a JSON summary: p50/p90 per query and path, the p50 overhead in ms and %.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from service.rdf import OxigraphProcess, TripleStore  # noqa: E402

EX = "https://heritage.example/"
PREFIXES = f"PREFIX ex: <{EX}> PREFIX rdfs: <http://www.w3.org/2000/01/rdf-schema#>\n"
MATERIALS = ["limestone", "marble", "sandstone", "plaster", "terracotta"]
STORE_URL_VARIABLE = "BENCH_OXIGRAPH_URL"


def object_triples(index: int) -> bytes:
    """About a dozen triples for one scanned object."""
    s, site = f"<{EX}object/{index}>", f"<{EX}site/{index % 40}>"
    label = "<http://www.w3.org/2000/01/rdf-schema#label>"
    lines = [
        f"{s} <http://www.w3.org/1999/02/22-rdf-syntax-ns#type> <{EX}Object> .",
        f'{s} {label} "Capital fragment {index}"@en .',
        f'{s} <{EX}material> "{MATERIALS[index % len(MATERIALS)]}" .',
        f'{s} <{EX}index> "{index}"^^<http://www.w3.org/2001/XMLSchema#integer> .',
        f'{s} <{EX}vertices> "{1000 + index * 37}"^^<http://www.w3.org/2001/XMLSchema#integer> .',
        f"{s} <{EX}scan> <{EX}scan/{index}> .",
        f'<{EX}scan/{index}> <{EX}format> "ply" .',
        f'<{EX}scan/{index}> <{EX}sha256> "{index:064x}" .',
        f"{s} <{EX}site> {site} .",
        f'{site} {label} "Site {index % 40}" .',
    ]
    return ("\n".join(lines) + "\n").encode()


QUERIES = {
    "ask": (PREFIXES + "ASK { ?o a ex:Object }", "application/sparql-results+json"),
    "one object": (
        PREFIXES + f"SELECT ?p ?v WHERE {{ <{EX}object/7> ?p ?v }}",
        "application/sparql-results+json",
    ),
    "100 labels": (
        PREFIXES + "SELECT ?o ?label WHERE { ?o a ex:Object ; rdfs:label ?label } LIMIT 100",
        "application/sparql-results+json",
    ),
    "count by material": (
        PREFIXES
        + "SELECT ?m (COUNT(?o) AS ?n) WHERE { ?o ex:material ?m } GROUP BY ?m ORDER BY ?m",
        "application/sparql-results+json",
    ),
    "2000 rows json": (
        PREFIXES + "SELECT ?o ?label WHERE { ?o a ex:Object ; rdfs:label ?label } LIMIT 2000",
        "application/sparql-results+json",
    ),
    "2000 rows csv": (
        PREFIXES + "SELECT ?o ?label WHERE { ?o a ex:Object ; rdfs:label ?label } LIMIT 2000",
        "text/csv",
    ),
    "construct one": (
        PREFIXES + f"CONSTRUCT {{ <{EX}object/7> ?p ?v }} WHERE {{ <{EX}object/7> ?p ?v }}",
        "text/turtle",
    ),
    "construct 2000 objects": (
        PREFIXES + "CONSTRUCT { ?o rdfs:label ?l } WHERE { ?o a ex:Object ; rdfs:label ?l }",
        "application/n-triples",
    ),
}


def app_factory():  # type: ignore[no-untyped-def]
    """The router on a minimal app, as the uvicorn child serves it."""
    from contextlib import asynccontextmanager
    from types import SimpleNamespace

    from fastapi import FastAPI

    from service.errors import install_problem_handlers
    from service.sparql.routes import router
    from service.timing import ServerTimingMiddleware

    @asynccontextmanager
    async def lifespan(app: FastAPI):  # type: ignore[no-untyped-def]
        app.state.triple_store = TripleStore.for_oxigraph(os.environ[STORE_URL_VARIABLE])
        yield
        await app.state.triple_store.aclose()

    app = FastAPI(lifespan=lifespan)
    app.state.settings = SimpleNamespace(sparql_timeout_seconds=30, sparql_max_rows=10_000)
    app.add_middleware(ServerTimingMiddleware)
    install_problem_handlers(app)
    app.include_router(router)
    return app


def start_proxy(store_url: str, port: int, log: Path) -> subprocess.Popen[bytes]:
    env = {**os.environ, STORE_URL_VARIABLE: store_url, "PYTHONPATH": str(REPO_ROOT)}
    command = [
        sys.executable,
        "-m",
        "uvicorn",
        "bench.bench_sparql_overhead:app_factory",
        "--factory",
        "--port",
        str(port),
        "--log-level",
        "warning",
        "--no-access-log",
    ]
    process = subprocess.Popen(
        command, cwd=REPO_ROOT, env=env, stdout=log.open("wb"), stderr=subprocess.STDOUT
    )
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise RuntimeError(f"the proxy exited:\n{log.read_text()}")
        try:
            if httpx.get(f"http://127.0.0.1:{port}/sparql?query=ASK%7B%7D").status_code == 200:
                return process
        except httpx.TransportError:
            pass
        time.sleep(0.1)
    process.kill()
    raise RuntimeError(f"the proxy did not start:\n{log.read_text()}")


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
        return port


def time_query(
    client: httpx.Client, url: str, query: str, accept: str, repeat: int
) -> tuple[list[float], int]:
    """Sorted latencies in ms, and the answer's size in bytes."""
    form = {"query": query}
    headers = {"Accept": accept}
    for _ in range(max(10, repeat // 10)):  # warm the pools and the store's caches
        client.post(url, data=form, headers=headers).raise_for_status()
    timings = []
    size = 0
    for _ in range(repeat):
        started = time.perf_counter()
        answer = client.post(url, data=form, headers=headers)
        answer.raise_for_status()
        timings.append((time.perf_counter() - started) * 1000)
        size = len(answer.content)
    return sorted(timings), size


def percentile(sorted_values: list[float], fraction: float) -> float:
    return sorted_values[min(len(sorted_values) - 1, int(fraction * len(sorted_values)))]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, default=2000)
    parser.add_argument("--repeat", type=int, default=200)
    args = parser.parse_args()

    with tempfile.TemporaryDirectory(prefix="bench-sparql-") as scratch:
        root = Path(scratch)
        with OxigraphProcess(root / "oxigraph", timeout_seconds=30, union_default_graph=True) as ox:
            store = TripleStore.for_oxigraph(ox.url)
            started = time.perf_counter()
            for index in range(args.objects):
                store.put_graph(f"{EX}graph/object/{index}", object_triples(index))
            seed_seconds = time.perf_counter() - started
            store.close()

            port = free_port()
            proxy = start_proxy(ox.url, port, root / "proxy.log")
            results = {}
            try:
                with httpx.Client(timeout=60) as client:
                    for name, (query, accept) in QUERIES.items():
                        direct, size = time_query(
                            client, f"{ox.url}/query", query, accept, args.repeat
                        )
                        proxied, _ = time_query(
                            client, f"http://127.0.0.1:{port}/sparql", query, accept, args.repeat
                        )
                        d50, p50 = statistics.median(direct), statistics.median(proxied)
                        results[name] = {
                            "bytes": size,
                            "direct_p50_ms": round(d50, 3),
                            "direct_p90_ms": round(percentile(direct, 0.9), 3),
                            "proxy_p50_ms": round(p50, 3),
                            "proxy_p90_ms": round(percentile(proxied, 0.9), 3),
                            "overhead_p50_ms": round(p50 - d50, 3),
                            "overhead_p50_percent": round(100 * (p50 - d50) / d50, 1),
                        }
            finally:
                proxy.terminate()
                proxy.wait(10)

    print(f"seeded {args.objects} objects ({args.objects * 10} triples) in {seed_seconds:.1f} s")
    print(f"{'query':<24}{'bytes':>9}{'direct p50':>12}{'proxy p50':>11}{'+ms':>8}{'+%':>8}")
    for name, row in results.items():
        print(
            f"{name:<24}{row['bytes']:>9}{row['direct_p50_ms']:>12.2f}{row['proxy_p50_ms']:>11.2f}"
            f"{row['overhead_p50_ms']:>8.2f}{row['overhead_p50_percent']:>8.1f}"
        )
    summary = {
        "objects": args.objects,
        "repeat": args.repeat,
        "seed_seconds": round(seed_seconds, 2),
        "cpus": os.cpu_count(),
        "queries": results,
    }
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
