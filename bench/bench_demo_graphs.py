"""Every graph of the whole demo collection in the triple store (linked-data issue): load
`heritage demo` into a fresh `heritage serve`, let its worker ingest and analyse every scan,
then compare per object and per scan the triples of the API's Turtle with those in the store.

Target: 100 % of the graphs in the store, equal counts; no outbox entry dead or retried past
the backoff limit. Writes docs/bench/demo_graphs.json.

    python bench/bench_demo_graphs.py [--limit N] [--viewpoints 300]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import httpx

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from service.cli import main as heritage  # noqa: E402
from tests.support.graphs import graph_counts  # noqa: E402
from tests.support.serve import Serve, wait_for  # noqa: E402

BASE_IRI = "http://127.0.0.1:8000/"


def _analysis_states(url: str) -> Counter[str]:
    scans = []
    offset = 0
    while True:
        page = httpx.get(f"{url}/scans", params={"limit": 100, "offset": offset}, timeout=30).json()
        scans += page["items"]
        offset += len(page["items"])
        if not page["items"] or offset >= page["total"]:
            break
    return Counter(
        httpx.get(f"{url}/scans/{s['id']}/analysis", timeout=30).json()["status"] for s in scans
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--limit", type=int, help="only the first N demo objects")
    parser.add_argument("--viewpoints", type=int, default=300)
    parser.add_argument("--out", type=Path, default=REPO_ROOT / "docs/bench/demo_graphs.json")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="heritage-demo-graphs-") as scratch:
        serve = Serve(
            Path(scratch) / "data",
            Path(scratch) / "serve.log",
            HERITAGE_ANALYSIS_VIEWPOINTS=str(args.viewpoints),
        )
        try:
            key = serve.key("curator")["Authorization"].removeprefix("Bearer ")
            started = time.monotonic()
            demo = ["demo", "--no-progress", "--url", serve.url, "--key", key]
            if args.limit:
                demo += ["--limit", str(args.limit)]
            assert heritage(demo) == 0
            total = int(httpx.get(f"{serve.url}/scans", params={"limit": 1}).json()["total"])

            def analysed() -> bool:
                states = _analysis_states(serve.url)
                print(
                    f"  {time.monotonic() - started:6.0f} s  analyses: {dict(states)}", flush=True
                )
                return states["ready"] + states["failed"] == total

            wait_for(analysed, timeout=4 * 3600, interval=15, what="every analysis")
            wait_for(
                lambda: httpx.get(f"{serve.url}/health").json()["graph_outbox"]["pending"] == 0,
                timeout=600,
                interval=2,
                what="an empty outbox",
            )
            outbox = httpx.get(f"{serve.url}/health").json()["graph_outbox"]
            counts = graph_counts(serve.url, BASE_IRI)
            states = _analysis_states(serve.url)
        finally:
            serve.stop()
    kinds = sorted({c.kind for c in counts})
    per_kind = {
        kind: {
            "graphs": sum(c.kind == kind for c in counts),
            "in_store_whole": sum(c.kind == kind and c.store == c.api for c in counts),
            "triples_api": sum(c.api for c in counts if c.kind == kind),
            "triples_store": sum(c.store for c in counts if c.kind == kind),
        }
        for kind in kinds
    }
    summary = {
        "objects_and_scans": len(counts),
        "analyses": dict(states),
        "outbox_after": outbox,
        "per_kind": per_kind,
        "all_whole": all(c.store == c.api for c in counts),
        "minutes": round((time.monotonic() - started) / 60, 1),
        "mismatches": [vars(c) for c in counts if c.store != c.api],
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(summary, indent=2) + "\n")
    for kind, row in per_kind.items():
        print(
            f"{kind:<7} {row['in_store_whole']}/{row['graphs']} graphs whole in the store; "
            f"triples API {row['triples_api']}, store {row['triples_store']}"
        )
    print(f"outbox after: {outbox}; analyses {dict(states)}")


if __name__ == "__main__":
    main()
