"""Benchmarks of the service foundation, against a real `heritage serve` over loopback.

1. Upload of a 1.1M-vertex binary PLY: peak RSS growth of the API process over its idle RSS
   (target <= 64 MiB) and throughput (target >= 200 MB/s).
2. Ingest of that scan by a real worker: task start -> `ready` (target <= 3 s on 2 cores).
3. `GET /scans/{id}` latency at 100 requests/s while the worker ingests large scans
   (target p99 < 50 ms).

    python bench/bench_service.py [--vertices 1100000] [--uploads 5] [--seconds 20]

Prints a JSON summary; docs/performance.md records the figures.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from datetime import datetime
from pathlib import Path

import httpx

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from bench.bench_ingest_geometry import write_relief_ply  # noqa: E402
from tests.support.serve import Serve, wait_for  # noqa: E402

MiB = 1024 * 1024


def proc_status(pid: int) -> dict[str, int]:
    """VmRSS and VmHWM (peak RSS) of a process, in bytes."""
    values = {}
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        key, _, rest = line.partition(":")
        if key in ("VmRSS", "VmHWM"):
            values[key] = int(rest.split()[0]) * 1024
    return values


def reset_peak_rss(pid: int) -> None:
    Path(f"/proc/{pid}/clear_refs").write_text("5")  # resets VmHWM to the current RSS


def variant(source: Path, target: Path, index: int) -> Path:
    """Same mesh, different bytes (a comment line changes), so uploads are not deduplicated."""
    data = source.read_bytes()
    marker = b"comment synthetic relief"
    target.write_bytes(
        data.replace(marker, f"comment variant {index:07d} relief".encode()[: len(marker)], 1)
    )
    return target


def upload(serve: Serve, headers: dict[str, str], path: Path) -> tuple[dict, float]:  # type: ignore[type-arg]
    start = time.perf_counter()
    with open(path, "rb") as f:
        response = httpx.post(
            f"{serve.url}/scans",
            headers=headers,
            timeout=120,
            files={"file": (path.name, f, "application/octet-stream")},
        )
    elapsed = time.perf_counter() - start
    response.raise_for_status()
    return response.json(), elapsed


def bench_uploads(serve: Serve, headers: dict[str, str], files: list[Path]) -> dict[str, object]:
    pid = serve.process.pid
    upload(serve, headers, files[0])  # warm up: imports, first connection, first SQL
    time.sleep(1.0)
    idle = proc_status(pid)["VmRSS"]
    reset_peak_rss(pid)
    rates, scans = [], []
    for path in files[1:]:
        scan, seconds = upload(serve, headers, path)
        rates.append(path.stat().st_size / seconds / 1e6)
        scans.append(scan)
    peak = proc_status(pid)["VmHWM"]
    return {
        "file_mb": round(files[0].stat().st_size / 1e6, 1),
        "uploads": len(rates),
        "idle_rss_mib": round(idle / MiB, 1),
        "peak_rss_mib": round(peak / MiB, 1),
        "peak_rss_growth_mib": round((peak - idle) / MiB, 1),
        "throughput_mb_s_median": round(statistics.median(rates), 1),
        "throughput_mb_s_min": round(min(rates), 1),
        "scan_ids": [s["id"] for s in scans],
    }


def ingest_seconds(serve: Serve, scan_id: str) -> float:
    def finished() -> dict | None:  # type: ignore[type-arg]
        scan = httpx.get(f"{serve.url}/scans/{scan_id}", timeout=10).json()
        return scan if scan["status"] != "pending" else None

    scan = wait_for(finished, timeout=300, interval=0.2, what="ingest")
    assert scan["status"] == "ready", scan  # type: ignore[index]
    job = httpx.get(f"{serve.url}{scan['links']['ingest_job']}", timeout=10).json()  # type: ignore[index]
    started = datetime.fromisoformat(job["started_at"])
    finished_at = datetime.fromisoformat(job["finished_at"])
    return (finished_at - started).total_seconds()


async def _get(reader: asyncio.StreamReader, writer: asyncio.StreamWriter, request: bytes) -> float:
    """One GET on a keep-alive connection; returns the server's own time (Server-Timing), s."""
    writer.write(request)
    head = await reader.readuntil(b"\r\n\r\n")
    status = int(head.split(b" ", 2)[1])
    length = next(
        int(line.split(b":")[1])
        for line in head.split(b"\r\n")
        if line.lower().startswith(b"content-length:")
    )
    await reader.readexactly(length)
    if status != 200:
        raise RuntimeError(f"GET answered {status}")
    timing = next(
        line for line in head.split(b"\r\n") if line.lower().startswith(b"server-timing:")
    )
    return float(timing.split(b"dur=")[1]) / 1000


async def latency_under_load(
    url: str, rate: float, seconds: float
) -> tuple[list[float], list[float]]:
    """Open-loop load: a request is due every 1/rate s whatever the answers do, and latency is
    counted from when it was due (no coordinated omission). Raw HTTP/1.1 keep-alive
    connections keep the load generator's own overhead far below the server's."""
    parsed = httpx.URL(url)
    request = (f"GET {parsed.raw_path.decode()} HTTP/1.1\r\nHost: {parsed.host}\r\n\r\n").encode()
    idle: asyncio.Queue[tuple[asyncio.StreamReader, asyncio.StreamWriter]] = asyncio.Queue()
    opened = []
    latencies: list[float] = []
    server_times: list[float] = []

    async def one(due: float) -> None:
        if idle.empty():
            connection = await asyncio.open_connection(parsed.host, parsed.port)
            opened.append(connection)
        else:
            connection = idle.get_nowait()
        server_times.append(await _get(*connection, request))
        latencies.append(time.perf_counter() - due)
        idle.put_nowait(connection)

    for _ in range(4):
        connection = await asyncio.open_connection(parsed.host, parsed.port)
        opened.append(connection)
        idle.put_nowait(connection)
    tasks = []
    begin = time.perf_counter() + 0.05
    for i in range(int(rate * seconds)):
        due = begin + i / rate
        await asyncio.sleep(max(0.0, due - time.perf_counter()))
        tasks.append(asyncio.create_task(one(due)))
    await asyncio.gather(*tasks)
    for _, writer in opened:
        writer.close()
    return latencies, server_times


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q * (len(ordered) - 1))))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vertices", type=int, default=1_100_000)
    parser.add_argument("--uploads", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--rate", type=float, default=100.0)
    args = parser.parse_args()

    with tempfile.TemporaryDirectory(prefix="heritage-bench-") as tmp:
        tmp_path = Path(tmp)
        source = tmp_path / "relief.ply"
        vertices, faces = write_relief_ply(source, args.vertices)
        files = [variant(source, tmp_path / f"relief-{i}.ply", i) for i in range(args.uploads + 1)]
        serve = Serve(tmp_path / "data", tmp_path / "serve.log", HERITAGE_EMBEDDED_WORKER="false")
        worker_log = open(tmp_path / "worker.log", "wb")  # noqa: SIM115
        worker = None
        try:
            curator = serve.key("curator")
            uploads = bench_uploads(serve, curator, files)

            worker = subprocess.Popen(
                [sys.executable, "-m", "service.cli", "worker"],
                env=serve.env,
                cwd=REPO_ROOT,
                stdout=worker_log,
                stderr=subprocess.STDOUT,
            )
            ingests = [ingest_seconds(serve, scan_id) for scan_id in uploads["scan_ids"]]  # type: ignore[union-attr]

            # Keep the worker busy with large ingests while the API is under read load.
            busy = [
                upload(serve, curator, variant(source, tmp_path / f"busy-{i}.ply", 1000 + i))[0]
                for i in range(int(args.seconds * 2) + 2)
            ]
            probe = f"{serve.url}/scans/{uploads['scan_ids'][0]}"  # type: ignore[index]
            measured: list[tuple[list[float], list[float]]] = []
            load = threading.Thread(
                target=lambda: measured.append(
                    asyncio.run(latency_under_load(probe, args.rate, args.seconds))
                )
            )
            load.start()
            busy_samples = []
            while load.is_alive():  # is the worker really busy while the API is measured?
                jobs = httpx.get(f"{serve.url}/jobs", params={"status": "running"}, timeout=10)
                busy_samples.append(jobs.json()["total"] > 0)
                time.sleep(0.5)
            load.join()
            latencies, server_times = measured[0]
            for scan in busy:
                ingest_seconds(serve, scan["id"])
        finally:
            if worker is not None:
                worker.terminate()
                worker.wait(60)
            worker_log.close()
            serve.stop()

    summary = {
        "mesh": {"vertices": vertices, "faces": faces},
        "upload": {k: v for k, v in uploads.items() if k != "scan_ids"},
        "ingest_seconds": {
            "median": round(statistics.median(ingests), 2),
            "max": round(max(ingests), 2),
            "runs": len(ingests),
        },
        "latency_ms": {
            "rate_per_s": args.rate,
            "requests": len(latencies),
            "p50": round(1000 * percentile(latencies, 0.50), 1),
            "p99": round(1000 * percentile(latencies, 0.99), 1),
            "max": round(1000 * max(latencies), 1),
            "server_p50": round(1000 * percentile(server_times, 0.50), 1),
            "server_p99": round(1000 * percentile(server_times, 0.99), 1),
            "worker_busy_fraction": round(sum(busy_samples) / len(busy_samples), 2),
        },
    }
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
