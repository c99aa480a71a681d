"""Benchmarks of the pages (issue 21), on loopback against `heritage serve` (embedded default).

1. The collection page with its facets at ``--objects`` records (100,000: the records issue's
   spreadsheet, imported with `heritage import`): time to the first byte and to the whole
   page, p50/p95 over ``--repeat`` loads of each of four searches (everything; one pattern;
   kind + style + a date range; words of the title). Targets: first byte <= 100 ms p95, whole
   page <= 1 s. Baseline, same run: the facet counts of one facet (objects per pattern)
   asked of the triple store through /sparql, as a page without the relational index would;
   and the first page after a change (the in-memory index rebuilt).
2. The scan page of a ``--scan-vertices`` (1.1 M) moulding: the size of its web copy (target
   <= 5 MB) beside the uploaded file's, and the time from navigation until the 3D viewer has
   drawn its first frame in Chromium (target <= 2 s), over ``--loads`` loads.

    python bench/bench_pages.py [--objects 100000] [--repeat 30] [--scan-vertices 1100000]

Writes docs/bench/pages.json.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from bench.bench_collection import write_collection  # noqa: E402
from synthetic import MouldingSpec, generate_moulding  # noqa: E402
from tests.browser.support import chromium_path, launch  # noqa: E402
from tests.support.serve import Serve, wait_for  # noqa: E402
from workers.geometry.mesh_write import encode_ply  # noqa: E402

SEARCHES = {
    "everything": "/",
    "one pattern": "/?pattern=dentil",
    "kind, style, dates": "/?kind=moulding&style=regency&from=1800&to=1820",
    "words": "/?q=cornice%2012",
}
SPARQL_FACET = (
    "PREFIX crm: <http://www.cidoc-crm.org/cidoc-crm/>\n"
    "SELECT ?pattern (COUNT(DISTINCT ?object) AS ?n) WHERE {\n"
    "  ?object crm:P65_shows_visual_item ?item . ?item crm:P2_has_type ?pattern }\n"
    "GROUP BY ?pattern"
)


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def timed_page(client: httpx.Client, url: str) -> tuple[float, float, int]:
    start = time.perf_counter()
    with client.stream("GET", url, headers={"Accept": "text/html"}) as response:
        chunks = response.iter_bytes()
        first = next(chunks, b"")
        first_byte = time.perf_counter() - start
        size = len(first) + sum(len(c) for c in chunks)
    assert response.status_code == 200, response.status_code
    return first_byte, time.perf_counter() - start, size


def collection_page(serve: Serve, repeat: int) -> dict[str, Any]:
    results: dict[str, Any] = {}
    with httpx.Client(base_url=serve.url, timeout=60) as client:
        for name, path in SEARCHES.items():
            timed_page(client, path)  # warm
            runs = [timed_page(client, path) for _ in range(repeat)]
            first = [1000 * r[0] for r in runs]
            whole = [1000 * r[1] for r in runs]
            results[name] = {
                "path": path,
                "first_byte_p50_ms": round(statistics.median(first), 1),
                "first_byte_p95_ms": round(percentile(first, 0.95), 1),
                "whole_p50_ms": round(statistics.median(whole), 1),
                "whole_p95_ms": round(percentile(whole, 0.95), 1),
                "bytes": runs[-1][2],
            }
            print(f"  {name:<20} first byte p95 {results[name]['first_byte_p95_ms']:7.1f} ms, "
                  f"whole p95 {results[name]['whole_p95_ms']:7.1f} ms")  # fmt: skip
        curator = serve.key("curator")
        # the first page after a change waits for the index to be rebuilt
        record = {"kind": "buck", "title": "One more buck", "identifiers": [{"value": "B-NEW-1"}]}
        assert client.post("/objects", json=record, headers=curator).status_code == 201
        results["first page after a change"] = {
            "whole_ms": round(1000 * timed_page(client, "/")[1], 1)
        }
        print(f"  first page after a change {results['first page after a change']['whole_ms']} ms")
        sparql = []
        for _ in range(3):
            start = time.perf_counter()
            answer = client.post("/sparql", data={"query": SPARQL_FACET}, headers=curator)
            assert answer.status_code == 200, answer.text
            sparql.append(1000 * (time.perf_counter() - start))
        results["baseline: one facet's counts by SPARQL"] = {
            "p50_ms": round(statistics.median(sparql), 1)
        }
        print(f"  baseline SPARQL facet   p50 {statistics.median(sparql):7.1f} ms")
    return results


def scan_page(serve: Serve, scratch: Path, vertices: int, loads: int) -> dict[str, Any]:
    spec = MouldingSpec(pattern="egg-and-dart", repeats=6, target_vertices=vertices, seed=5)
    mesh = generate_moulding(spec)
    path = scratch / "large.ply"
    path.write_bytes(encode_ply(mesh.vertices, mesh.faces))
    curator = serve.key("curator")
    with httpx.Client(base_url=serve.url, timeout=600) as client:
        with open(path, "rb") as f:
            made = client.post("/scans", headers=curator, files={"file": ("large.ply", f)})
        assert made.status_code == 201, made.text
        scan_id = made.json()["id"]
        wait_for(lambda: client.get(f"/scans/{scan_id}/analysis").json()["status"] == "ready",
                 timeout=1800, interval=2, what="the analysis")  # fmt: skip
        glb = client.get(f"/scans/{scan_id}/web.glb")
        assert glb.status_code == 200
    from playwright.sync_api import sync_playwright

    ready = []
    with sync_playwright() as playwright:
        browser = launch(playwright)
        for _ in range(loads + 1):  # the first load warms the browser's caches off the clock
            context = browser.new_context(viewport={"width": 1280, "height": 900})
            page = context.new_page()
            start = time.perf_counter()
            page.goto(f"{serve.url}/view/scans/{scan_id}")
            page.wait_for_function(
                "document.getElementById('viewer').dataset.state === 'ready'", timeout=60_000
            )
            ready.append(1000 * (time.perf_counter() - start))
            context.close()
        browser.close()
    ready = ready[1:]
    result = {
        "vertices": len(mesh.vertices),
        "uploaded_bytes": path.stat().st_size,
        "web_copy_bytes": len(glb.content),
        "viewer_ready_p50_ms": round(statistics.median(ready), 1),
        "viewer_ready_max_ms": round(max(ready), 1),
        "loads": len(ready),
    }
    print(f"  scan page: {result}")
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, default=100_000)
    parser.add_argument("--repeat", type=int, default=30)
    parser.add_argument("--scan-vertices", type=int, default=1_100_000)
    parser.add_argument("--loads", type=int, default=5)
    parser.add_argument("--out", type=Path, default=REPO_ROOT / "docs/bench/pages.json")
    args = parser.parse_args()
    if chromium_path() is None:
        raise SystemExit("the scan page needs Chromium: apt-get install chromium")
    with tempfile.TemporaryDirectory() as tmp:
        scratch = Path(tmp)
        sheet = scratch / "collection.csv"
        write_collection(sheet, args.objects)
        serve = Serve(scratch / "data", scratch / "serve.log")
        try:
            start = time.perf_counter()
            command = [sys.executable, "-m", "service.cli", "import", str(sheet)]
            subprocess.run(command, env=serve.env, cwd=REPO_ROOT, check=True, capture_output=True)
            print(f"imported {args.objects:,} objects in {time.perf_counter() - start:.0f} s")
            collection = collection_page(serve, args.repeat)
            scan = scan_page(serve, scratch, args.scan_vertices, args.loads)
        finally:
            serve.stop()
    out = {"objects": args.objects, "collection_page": collection, "scan_page": scan}
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
