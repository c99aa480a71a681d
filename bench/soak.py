"""A soak of the embedded default: `heritage serve` under mixed load for ``--minutes``.

The collection starts with the three real scans (tests/data/real) and a few records. Then,
all at once, each at its own rate (open loop: a request is due on the clock, whatever the
answers do, and its latency counts from when it was due):

| actor | rate |
|---|---|
| `GET /scans/{id}` of a random scan | 10 / s |
| `GET /scans` and `GET /objects` pages, alternately | 1 / s |
| a SPARQL SELECT over the collection | 1 / 2 s |
| `GET /scans/{id}/similar` | 1 / 5 s |
| an upload of a new moulding (20,000 vertices), analysed on ingest (300 viewpoints) | 1 / 30 s |
| a segmentation of a moulding, then a motif order from it | 1 / 2 min |

Measured after ``--warmup-minutes``: server errors (any 5xx), lost uploads (answered 201 but
not `ready` once the work has drained), the p50/p99 of `GET /scans/{id}` while the workers
run, and the RSS of every process (the API, each worker and its pool, the store), sampled
every 15 s: growth of each process's floor (its least RSS in 3 minutes) from the end of
the warm-up to the end. Then the consistency check.

Targets (issue 20): 0 lost uploads, 0 server errors, p99 `GET /scans/{id}` <= 100 ms,
RSS of every process flat (<= 10 % growth after the warm-up).

    python bench/soak.py [--minutes 30] [--warmup-minutes 5]

Writes docs/bench/soak.json.
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import sys
import tempfile
import threading
import time
from collections import Counter, defaultdict
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import httpx

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from synthetic import MouldingSpec, generate_moulding  # noqa: E402
from tests.reliability.support import consistency  # noqa: E402
from tests.service.test_objects import buck_record  # noqa: E402
from tests.support.real_data import DEMOSTHENES, LAURANA, LION  # noqa: E402
from tests.support.serve import Serve, wait_for  # noqa: E402

SPARQL = (
    "PREFIX crm: <http://www.cidoc-crm.org/cidoc-crm/> "
    "SELECT ?o ?label WHERE { ?o a crm:E22_Human-Made_Object ; ?p ?label "
    "FILTER(isLiteral(?label)) } LIMIT 50"
)
PATTERNS = ("egg-and-dart", "bead-and-reel", "dentil", "leaf")


class Soak:
    def __init__(self, serve: Serve, scratch: Path, seconds: float, warmup: float) -> None:
        self.serve, self.scratch = serve, scratch
        self.start = time.monotonic()
        self.end = self.start + seconds
        self.warmup_end = self.start + warmup
        self.curator = serve.key("curator")
        self.fabricator = serve.key("fabricator")
        self.scans: list[str] = []
        self.mouldings: list[str] = []
        self.uploaded: list[str] = []
        self.statuses: Counter[str] = Counter()
        self.by_route: dict[str, Counter[int]] = defaultdict(Counter)
        self.server_errors: list[str] = []
        self.actor_errors: list[str] = []
        self.latencies: list[tuple[float, float]] = []  # (when, seconds) of GET /scans/{id}
        self.rss: list[tuple[float, dict[str, int]]] = []
        self.lock = threading.Lock()

    # -- the actors ---------------------------------------------------------------------

    def every(self, period: float, act: Callable[[httpx.Client], None]) -> None:
        # Idle connections are dropped after 2 s, before uvicorn's keep-alive timeout (5 s)
        # closes them: an actor due every 5 s otherwise sent requests down a connection the
        # server was closing (2 ReadErrors in 30 minutes, the client's race, not the server's)
        limits = httpx.Limits(keepalive_expiry=2.0)
        with httpx.Client(base_url=self.serve.url, timeout=60, limits=limits) as client:
            due = time.monotonic()
            while due < self.end:
                time.sleep(max(0.0, due - time.monotonic()))
                try:
                    act(client)
                except httpx.HTTPError as exc:
                    self.note(f"{act.__name__}: {type(exc).__name__}", 599)
                except Exception as exc:  # the actor's own mistake: counted, and it goes on
                    with self.lock:
                        self.actor_errors.append(f"{act.__name__}: {exc!r}"[:300])
                due += period

    def note(self, what: str, status: int) -> None:
        with self.lock:
            self.statuses[f"{status // 100}xx"] += 1
            self.by_route[what][status] += 1
            if status >= 500:
                self.server_errors.append(f"{what}: {status}")

    def read_scan(self, client: httpx.Client) -> None:
        due = time.monotonic()
        scan_id = random.choice(self.scans)
        response = client.get(f"/scans/{scan_id}")
        took = time.monotonic() - due
        self.note("GET /scans/{id}", response.status_code)
        with self.lock:
            self.latencies.append((due, took))

    def list_pages(self, client: httpx.Client) -> None:
        path = random.choice(("/scans", "/objects"))
        response = client.get(path, params={"limit": 20, "offset": random.randint(0, 20)})
        self.note(f"GET {path}", response.status_code)

    def query(self, client: httpx.Client) -> None:
        response = client.post(
            "/sparql", data={"query": SPARQL}, headers={"Accept": "application/sparql-results+json"}
        )
        self.note("POST /sparql", response.status_code)

    def similar(self, client: httpx.Client) -> None:
        response = client.get(f"/scans/{random.choice(self.scans)}/similar")
        self.note("GET /scans/{id}/similar", response.status_code)

    def upload(self, client: httpx.Client) -> None:
        n = len(self.uploaded)
        spec = MouldingSpec(
            pattern=PATTERNS[n % len(PATTERNS)], repeats=4, target_vertices=20_000, seed=100 + n
        )
        path = generate_moulding(spec).save(self.scratch, f"moulding-{n}")["mesh"]
        with open(path, "rb") as f:
            response = client.post(
                "/scans",
                headers=self.curator,
                data={"units": "mm"},
                files={"file": (path.name, f, "application/octet-stream")},
            )
        path.unlink()
        self.note("POST /scans", response.status_code)
        if response.status_code == 201:
            scan_id = response.json()["id"]
            with self.lock:
                self.uploaded.append(scan_id)
                self.scans.append(scan_id)
                self.mouldings.append(scan_id)

    def order(self, client: httpx.Client) -> None:
        ready = [s for s in self.mouldings if client.get(f"/scans/{s}").json()["status"] == "ready"]
        if not ready:
            return
        posted = client.post(
            f"/scans/{random.choice(ready)}/segmentations", headers=self.fabricator, json={}
        )
        self.note("POST /scans/{id}/segmentations", posted.status_code)
        if posted.status_code != 202:
            return
        job_url = f"/jobs/{posted.json()['id']}"
        job: dict[str, Any] = {"status": "queued"}
        deadline = time.monotonic() + 300
        while time.monotonic() < min(deadline, self.end):
            job = client.get(job_url, headers=self.fabricator).json()
            if job["status"] not in ("queued", "running"):
                break
            time.sleep(2)
        if job["status"] != "succeeded" or not job["result"].get("found"):
            return
        ordered = client.post(
            "/fabrication-jobs",
            headers=self.fabricator,
            json={"source": {"segmentation_id": job["id"]}, "product": "motif"},
        )
        self.note("POST /fabrication-jobs", ordered.status_code)

    def sample_rss(self) -> None:
        while time.monotonic() < self.end:
            self.rss.append((time.monotonic(), rss_by_role(self.serve.process.pid)))
            time.sleep(15)

    # -- the run ------------------------------------------------------------------------

    def run(self) -> None:
        actors = [
            (0.1, self.read_scan),
            (1.0, self.list_pages),
            (2.0, self.query),
            (5.0, self.similar),
            (30.0, self.upload),
            (120.0, self.order),
        ]
        threads = [threading.Thread(target=self.every, args=a, daemon=True) for a in actors]
        threads.append(threading.Thread(target=self.sample_rss, daemon=True))
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()


def rss_by_role(root: int) -> dict[str, int]:
    """RSS (bytes) summed per role over ``root``'s descendants: the API, each worker's main
    process, its pool (forked: the same command line as its parent), the store."""
    parents, commands = {}, {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            commands[int(entry.name)] = (entry / "cmdline").read_bytes().replace(b"\0", b" ")
            parents[int(entry.name)] = int(stat[1])
        except OSError:
            continue
    roles: dict[str, int] = defaultdict(int)
    for pid, command in commands.items():
        ancestor = pid
        while ancestor not in (0, 1, root) and ancestor in parents:
            ancestor = parents[ancestor]
        if ancestor != root and pid != root:
            continue
        text = command.decode(errors="replace")
        if "store_server" in text:
            role = "store"
        elif " worker " in text:
            queues = text.split("--queues ", 1)[1].split()[0] if "--queues" in text else "all"
            forked = commands.get(parents.get(pid, 0)) == command
            role = f"worker {queues}" + (" (pool)" if forked else "")
        elif " serve " in text:
            role = "api"
        else:
            continue
        try:
            for line in Path(f"/proc/{pid}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    roles[role] += int(line.split()[1]) * 1024
        except OSError:
            continue
    return dict(roles)


def seed(soak: Soak) -> None:
    serve = soak.serve
    for path in (LAURANA, LION, DEMOSTHENES):
        with open(path, "rb") as f:
            response = httpx.post(
                f"{serve.url}/scans",
                headers=soak.curator,
                files={"file": (path.name, f, "application/octet-stream")},
                timeout=120,
            )
        response.raise_for_status()
        soak.scans.append(response.json()["id"])
    for n in range(10):
        created = httpx.post(
            f"{serve.url}/objects",
            headers=soak.curator,
            json=buck_record(f"SOAK-B-{n:03d}"),
            timeout=30,
        )
        created.raise_for_status()


#: RSS samples (15 s apart) whose least value is a window's floor: 3 minutes
FLOOR_SAMPLES = 12


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def summarise(soak: Soak, minutes: float, drained_seconds: float) -> dict[str, Any]:
    after = [took for when, took in soak.latencies if when >= soak.warmup_end]
    samples = [(t, r) for t, r in soak.rss if t >= soak.warmup_end]
    growth: dict[str, dict[str, float]] = {}
    if len(samples) >= 2 * FLOOR_SAMPLES:
        # The floor of each window, not its mean: a pool process sampled mid-job holds that
        # job's mesh (500 MiB more, then freed); what a leak raises is the floor between jobs.
        first, last = samples[:FLOOR_SAMPLES], samples[-FLOOR_SAMPLES:]
        for role in sorted({role for _, r in samples for role in r}):
            begin = min(r.get(role, 0) for _, r in first) / 2**20
            end = min(r.get(role, 0) for _, r in last) / 2**20
            growth[role] = {
                "after_warmup_mib": round(begin, 1),
                "at_end_mib": round(end, 1),
                "growth_percent": round(100 * (end / begin - 1), 1) if begin else 0.0,
            }
    return {
        "minutes": minutes,
        "requests": dict(soak.statuses),
        "requests_by_route": {route: dict(c) for route, c in sorted(soak.by_route.items())},
        "server_errors": soak.server_errors,
        "load_generator_errors": soak.actor_errors,
        "uploads": len(soak.uploaded),
        "get_scan_after_warmup": {
            "requests": len(after),
            "p50_ms": round(1000 * statistics.median(after), 1) if after else None,
            "p99_ms": round(1000 * percentile(after, 0.99), 1) if after else None,
            "max_ms": round(1000 * max(after), 1) if after else None,
        },
        "rss": growth,
        # the whole series, to tell a high-water mark that levels off from a leak
        "rss_series_mib": [
            {
                "minute": round((t - soak.start) / 60, 1),
                **{k: round(v / 2**20) for k, v in r.items()},
            }
            for t, r in soak.rss
        ],
        "drained_after_load_seconds": round(drained_seconds, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=30.0)
    parser.add_argument("--warmup-minutes", type=float, default=5.0)
    parser.add_argument("--out", type=Path, default=REPO_ROOT / "docs/bench/soak.json")
    args = parser.parse_args()
    random.seed(7)
    with tempfile.TemporaryDirectory(prefix="soak-") as tmp:
        scratch = Path(tmp)
        serve = Serve(scratch / "data", scratch / "serve.log")
        try:
            soak = Soak(serve, scratch, args.minutes * 60, args.warmup_minutes * 60)
            seed(soak)
            soak.run()
            load_ended = time.monotonic()

            def settled() -> bool:
                return consistency(serve.settings(), graphs=False).ok

            wait_for(settled, timeout=1800, interval=5, what="the work to drain")
            drained = time.monotonic() - load_ended
            summary = summarise(soak, args.minutes, drained)
            states = Counter(
                httpx.get(f"{serve.url}/scans/{s}", timeout=10).json().get("status", "gone")
                for s in soak.uploaded
            )
            summary["uploads_by_status"] = dict(states)
            summary["lost_uploads"] = len(soak.uploaded) - states.get("ready", 0)
            report = consistency(serve.settings())
            summary["consistency"] = {"ok": report.ok, "problems": report.problems[:20]}
        finally:
            serve.stop()
    summary = {
        "when": datetime.now(UTC).isoformat(timespec="seconds"),
        "machine": "2 cores, shared",
        "layout": "heritage serve, embedded default (SQLite, filesystem broker, 2 workers)",
        "targets": "0 lost uploads, 0 server errors, p99 GET /scans/{id} <= 100 ms, "
        "RSS growth <= 10 % after warm-up",
        **summary,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
