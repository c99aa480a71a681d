"""Benchmarks of the collection records (records issue).

1. Bulk import of a synthetic collection spreadsheet (`heritage import`): records/s
   (target >= 2,000/s).
2. The example queries of ontology/queries/ against the imported collection (100,000 objects,
   about 4 million triples): p50 through the service's /sparql (target <= 50 ms) and the
   endpoint's overhead over the store queried directly (target <= 20 %), in one run.

Each store server is measured in the same run, one after the other: the embedded store of
`heritage serve` (pyoxigraph on a Unix socket) and `oxigraph serve` (docker-compose's).

    python bench/bench_collection.py [--objects 100000] [--repeat 15] [--stores embedded,oxigraph]
"""

from __future__ import annotations

import argparse
import csv
import json
import random
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from service.rdf import EmbeddedStoreProcess, OxigraphProcess, StoreChild, TripleStore  # noqa: E402
from tests.support.serve import Serve  # noqa: E402

PATTERNS = [
    "egg and dart",
    "bead and reel",
    "dentil",
    "fret",
    "greek key",
    "guilloche",
    "anthemion-palmette",
    "leaf",
    "rope",
]
MATERIALS = ["plaster", "composition plaster"]
MAKERS = ["George Jackson and Sons", "Jackson and Sons", "Another Firm", "Bielefeld"]
STYLES = ["regency", "neoclassical", "greek revival"]
COLUMNS = [
    "identifier",
    "kind",
    "title",
    "description",
    "historical marks",
    "designer/maker",
    "dates",
    "material",
    "technique",
    "style",
    "pattern names",
    "storage location",
    "installation locations",
    "made from",
]


def write_collection(path: Path, objects: int, seed: int = 7) -> None:
    """Chains of one buck, one mould and eight mouldings, like a workshop's stock."""
    rng = random.Random(seed)
    with open(path, "w", newline="") as f:
        out = csv.writer(f)
        out.writerow(COLUMNS)
        for n in range(objects):
            chain, position = divmod(n, 10)
            year = rng.randint(1780, 1860)
            maker = rng.choice(MAKERS)
            if position == 0:
                row = [
                    f"B-{chain:06d}",
                    "buck",
                    f"Buck {chain}",
                    "Carved buck",
                    "",
                    maker,
                    f"c. {year}",
                    "hardwood",
                    "carving",
                    "",
                    "",
                    f"Store {chain % 7}",
                    "",
                    "",
                ]
            elif position == 1:
                row = [
                    f"M-{chain:06d}",
                    "mould",
                    f"Mould {chain}",
                    "Plaster mould",
                    "",
                    maker,
                    str(year),
                    "plaster",
                    "casting",
                    "",
                    "",
                    f"Store {chain % 7}",
                    "",
                    f"B-{chain:06d}",
                ]
            else:
                identifier = "GJS-C-001" if n == 2 else f"C-{n:07d}"
                patterns = "; ".join(rng.sample(PATTERNS, rng.randint(1, 2)))
                row = [
                    identifier,
                    "moulding",
                    f"Cornice {n}",
                    f"A run of cornice, number {n}",
                    "pencilled number on the back" if n % 5 == 0 else "",
                    maker,
                    f"{year}-{year + rng.randint(0, 5)}",
                    rng.choice(MATERIALS),
                    "casting",
                    rng.choice(STYLES),
                    patterns,
                    f"Store {chain % 7}",
                    f"House {rng.randint(1, 500)}; House {rng.randint(1, 500)}",
                    f"M-{chain:06d}",
                ]
            out.writerow(row)


STORES: dict[str, type[StoreChild]] = {
    "embedded": EmbeddedStoreProcess,
    "oxigraph": OxigraphProcess,
}


def timed_direct(store: TripleStore, query: str, repeat: int) -> list[float]:
    """Wall times of one query sent to the store itself (form POST, keep-alive)."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        store.query(query)
        times.append(time.perf_counter() - start)
    return times


def timed_queries(
    url: str, query: str, repeat: int, key: dict[str, str] | None = None
) -> list[float]:
    """Wall times of one query sent `repeat` times as a form POST (SPARQL 1.1 Protocol)."""
    times = []
    headers = {"Accept": "application/sparql-results+json", **(key or {})}
    with httpx.Client(timeout=60) as client:
        for _ in range(repeat):
            start = time.perf_counter()
            response = client.post(url, data={"query": query}, headers=headers)
            response.raise_for_status()
            times.append(time.perf_counter() - start)
    return times


def measure(kind: str, sheet: Path, scratch: Path, objects: int, repeat: int) -> dict[str, object]:
    """Import the sheet into a `heritage serve` on a fresh store of ``kind``; time the queries."""
    options: dict[str, object] = {"timeout_seconds": 60, "union_default_graph": True}
    # the datasets as deployed (docs/access.md): beside the embedded store's own, or one
    # `oxigraph serve` each; the import writes each record to every dataset it may enter
    audiences: dict[str, StoreChild] = {}
    if kind == "embedded":
        store = EmbeddedStoreProcess(
            scratch / "oxigraph", datasets=("public", "restricted"), **options
        ).start()
    else:
        store = STORES[kind](scratch / "oxigraph", **options).start()
        audiences = {n: STORES[kind](scratch / f"oxigraph-{n}", **options).start()
                     for n in ("public", "restricted")}  # fmt: skip
    serve = Serve(
        scratch / "data",
        scratch / "serve.log",
        HERITAGE_SPARQL_URL=store.url,
        HERITAGE_EMBEDDED_WORKER="false",
        HERITAGE_SPARQL_MAX_ROWS="100000",
        **{f"HERITAGE_SPARQL_{n.upper()}_URL": s.url for n, s in audiences.items()},
    )
    direct = TripleStore.for_oxigraph(store.url, timeout_seconds=120)
    try:
        start = time.perf_counter()
        result = subprocess.run(
            [sys.executable, "-m", "service.cli", "import", str(sheet)],
            env=serve.env,
            cwd=REPO_ROOT,
            capture_output=True,
            text=True,
        )
        import_seconds = time.perf_counter() - start
        if result.returncode != 0:
            raise SystemExit(result.stdout + result.stderr)
        count = direct.select("SELECT (COUNT(*) AS ?n) WHERE { GRAPH ?g { ?s ?p ?o } }")
        triple_count = int(count[0]["n"]["value"])
        queries = {}
        curator = serve.key("curator")  # answered from the whole collection, as `direct`
        for path in sorted((REPO_ROOT / "ontology" / "queries").glob("*.rq")):
            query = path.read_text()
            timed_queries(f"{serve.url}/sparql", query, 2, curator)  # warm both caches
            d = statistics.median(timed_direct(direct, query, repeat))
            p = statistics.median(timed_queries(f"{serve.url}/sparql", query, repeat, curator))
            queries[path.stem] = {
                "direct_p50_ms": round(1000 * d, 1),
                "sparql_p50_ms": round(1000 * p, 1),
                "overhead_pct": round(100 * (p - d) / d, 1),
            }
            print(
                f"{kind:<9} {path.stem:<34} direct {1000 * d:8.1f} ms  /sparql {1000 * p:8.1f} ms"
            )
    finally:
        direct.close()
        serve.stop()
        for server in (store, *audiences.values()):
            server.stop()
    return {
        "triples": triple_count,
        "import": {
            "seconds": round(import_seconds, 1),
            "records_per_s": round(objects / import_seconds),
        },
        "queries": queries,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, default=100_000)
    parser.add_argument("--repeat", type=int, default=15)
    parser.add_argument("--stores", default="embedded,oxigraph", help="comma-separated kinds")
    args = parser.parse_args()
    results = {}
    with tempfile.TemporaryDirectory(prefix="heritage-bench-") as tmp:
        tmp_path = Path(tmp)
        sheet = tmp_path / "collection.csv"
        write_collection(sheet, args.objects)
        for kind in args.stores.split(","):
            scratch = tmp_path / kind
            scratch.mkdir()
            results[kind] = measure(kind, sheet, scratch, args.objects, args.repeat)
    print(json.dumps({"objects": args.objects, "stores": results}, indent=2))


if __name__ == "__main__":
    main()
