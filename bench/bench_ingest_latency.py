"""A small upload's time to `ready` while the analysis queue is busy, against a real
`heritage serve`, side by side with the layout it replaced.

Two runs, one after the other on the same machine: the embedded default (an ingest worker
and a worker for the rest, `EMBEDDED_WORKER_GROUPS`), and the baseline of one worker of
concurrency 1 for every queue (what `heritage serve` ran before). In each, a researcher
first asks for ``--analyses`` full analyses (300 viewpoints) of a 150,000-vertex moulding;
then a curator uploads ``--uploads`` small scans (the Laurana bust's size, 25,000 vertices),
one every ``--every`` seconds, and the time from the 201 to `ready` is taken for each.

Target (issue 20): p95 <= 5 s with a busy analysis queue.

    python bench/bench_ingest_latency.py [--uploads 20] [--analyses 8] [--every 2]

Writes docs/bench/ingest_latency.json.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import httpx

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from synthetic import MouldingSpec, generate_moulding  # noqa: E402
from tests.support.real_data import LAURANA  # noqa: E402
from tests.support.serve import Serve, wait_for  # noqa: E402

ALL_QUEUES = "ingest,analysis,fabrication,similarity"


def variant(index: int) -> bytes:
    """The bust with one comment changed: the same mesh, bytes of its own (no dedup)."""
    data = LAURANA.read_bytes()
    header_end = data.index(b"end_header")
    return data[:header_end] + f"comment variant {index}\n".encode() + data[header_end:]


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def status(serve: Serve, scan_id: str) -> str:
    return str(httpx.get(f"{serve.url}/scans/{scan_id}", timeout=10).json()["status"])


def run(layout: str, scratch: Path, heavy: Path, args: argparse.Namespace) -> dict[str, object]:
    data = scratch / layout
    env = {"HERITAGE_ANALYSIS_ON_INGEST": "false"}  # only the analyses asked for queue up
    worker = None
    if layout == "one worker for every queue":
        env["HERITAGE_EMBEDDED_WORKER"] = "false"
    serve = Serve(data, scratch / f"{layout}.log", **env)
    try:
        if layout == "one worker for every queue":
            worker = subprocess.Popen(
                [sys.executable, "-m", "service.cli", "worker", "--queues", ALL_QUEUES,
                 "--concurrency", "1"],
                env=serve.env, cwd=REPO_ROOT, stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )  # fmt: skip
        curator, researcher = serve.key("curator"), serve.key("researcher")
        posted = httpx.post(
            f"{serve.url}/scans",
            headers=curator,
            files={"file": ("moulding.ply", heavy.read_bytes())},
            timeout=120,
        )
        heavy_id = posted.json()["id"]
        wait_for(lambda: status(serve, heavy_id) == "ready", timeout=600, what="the moulding")
        asked_for = set()
        for n in range(args.analyses):
            # options of their own: an analysis asked for again with the same ones is the
            # one already waiting
            asked = httpx.post(
                f"{serve.url}/scans/{heavy_id}/analyses",
                headers=researcher,
                json={"viewpoints": 300 + n},
                timeout=30,
            )
            assert asked.status_code == 202, asked.text
            asked_for.add(asked.json()["id"])
        assert len(asked_for) == args.analyses
        time.sleep(3)  # the first analysis is running
        latencies = []
        for n in range(args.uploads):
            started = time.monotonic()
            response = httpx.post(
                f"{serve.url}/scans",
                headers=curator,
                files={"file": (f"bust-{n}.ply", variant(n))},
                timeout=120,
            )
            assert response.status_code == 201, response.text
            scan_id = response.json()["id"]
            wait_for(lambda s=scan_id: status(serve, s) != "pending", timeout=900, interval=0.05)
            latencies.append(time.monotonic() - started)
            assert status(serve, scan_id) == "ready"
            time.sleep(max(0.0, args.every - (time.monotonic() - started)))
        analyses = httpx.get(
            f"{serve.url}/jobs",
            params={"scan_id": heavy_id, "kind": "analysis"},
            headers=curator,
            timeout=10,
        ).json()
        busy = sum(1 for job in analyses["items"] if job["status"] in ("queued", "running"))
        done = sum(1 for job in analyses["items"] if job["status"] == "succeeded")
        return {
            "layout": layout,
            "uploads": len(latencies),
            "ready_seconds_p50": round(statistics.median(latencies), 2),
            "ready_seconds_p95": round(percentile(latencies, 0.95), 2),
            "ready_seconds_max": round(max(latencies), 2),
            "analyses_done_by_the_last_ready_upload": done,
            "analyses_still_queued_or_running_then": busy,
        }
    finally:
        if worker is not None:
            worker.terminate()
            worker.wait(60)
        serve.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uploads", type=int, default=20)
    parser.add_argument("--analyses", type=int, default=8)
    parser.add_argument("--every", type=float, default=2.0, help="seconds between uploads")
    parser.add_argument("--out", type=Path, default=REPO_ROOT / "docs/bench/ingest_latency.json")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="ingest-latency-") as tmp:
        scratch = Path(tmp)
        spec = MouldingSpec(pattern="egg-and-dart", repeats=8, target_vertices=150_000, seed=2)
        heavy = generate_moulding(spec).save(scratch, "moulding")["mesh"]
        runs = [run(layout, scratch, heavy, args) for layout in
                ("embedded default", "one worker for every queue")]  # fmt: skip
    summary = {
        "when": datetime.now(UTC).isoformat(timespec="seconds"),
        "machine": "2 cores, shared",
        "small_upload": "Laurana bust, 25,160 vertices, 50,000 faces (tests/data/real)",
        "busy_with": f"{args.analyses} analyses (300+ viewpoints) of a 150,000-vertex moulding",
        "target": "p95 ready <= 5 s",
        "runs": runs,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
