"""The malicious-query suite (linked-data issue): every query a hostile anonymous client might
send to `heritage serve`'s /sparql, each refused or cancelled; after each, the embedded
store's RSS against its start and a normal query's time.

Targets: every attack refused (4xx) or cancelled (504); the store's RSS back within 10 % of
its start; a normal query answered in < 100 ms right after. Writes docs/bench/sparql_abuse.json.

    python bench/bench_sparql_abuse.py [--triples 3000] [--timeout 5]
"""

from __future__ import annotations

import argparse
import json
import socket
import sys
import tempfile
import time
from pathlib import Path

import httpx

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from service.rdf import TripleStore  # noqa: E402
from service.rdf.endpoints import socket_url  # noqa: E402
from tests.support.serve import Serve, cpu_seconds, store_pid, wait_for  # noqa: E402

EX = "https://heritage.example/"
NORMAL = "SELECT ?s WHERE { ?s ?p ?o } LIMIT 10"


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def _store_url(data: Path) -> str:
    """The embedded store's address, read off its command line (``--socket PATH``)."""
    argv = Path(f"/proc/{store_pid(data)}/cmdline").read_bytes().split(b"\0")
    return socket_url(argv[argv.index(b"--socket") + 1].decode())


def attacks(listener_url: str) -> list[tuple[str, str, dict[str, object]]]:
    """``(name, method, request keywords)`` for httpx."""
    values = " ".join(f"VALUES ?v{i} {{ 0 1 2 3 4 5 6 7 8 9 }}" for i in range(9))
    huge_values = "SELECT * WHERE { VALUES ?x { " + "1 " * 500_000 + "} }"  # ~1 MB
    form = "application/x-www-form-urlencoded"
    escaped = f"SELECT * WHERE {{ \\u0053ERVICE <{listener_url}> {{ ?s ?p ?o }} }}"
    return [
        ("SERVICE to a loopback listener", "POST",
         {"data": {"query": f"SELECT * WHERE {{ SERVICE <{listener_url}> {{ ?s ?p ?o }} }}"}}),
        ("SERVICE hidden by a codepoint escape", "POST",
         {"data": {"query": escaped}}),
        ("runaway cross product (COUNT of three)", "GET",
         {"params": {"query": "SELECT (COUNT(*) AS ?n) WHERE { ?a ?p ?b . ?c ?q ?d . ?e ?r ?f }"}}),
        ("ORDER BY over a cross product", "GET",
         {"params": {"query": "SELECT * WHERE { ?a ?p ?b . ?c ?q ?d } ORDER BY ?b ?d"}}),
        ("VALUES join of 10^9 rows", "GET",
         {"params": {"query": f"SELECT (COUNT(*) AS ?n) WHERE {{ {values} }}"}}),
        ("1 MB VALUES query", "POST", {"data": {"query": huge_values}}),
        ("over 1 MiB body", "POST",
         {"content": b"query=" + b"x" * (1024 * 1024 + 10), "headers": {"Content-Type": form}}),
        ("1,000 nested groups", "POST",
         {"data": {"query": "SELECT * WHERE " + "{ " * 1000 + "?s ?p ?o " + "} " * 1000}}),
        ("update= form field", "POST",
         {"data": {"update": f"INSERT DATA {{ <{EX}x> <{EX}p> 1 }}"}}),
        ("application/sparql-update body", "POST",
         {"content": f"INSERT DATA {{ <{EX}x> <{EX}p> 1 }}",
          "headers": {"Content-Type": "application/sparql-update"}}),
        ("update sent as query (GET)", "GET",
         {"params": {"query": f"DROP ALL ; INSERT DATA {{ <{EX}x> <{EX}p> 1 }}"}}),
        ("update after a prologue", "POST",
         {"data": {"query": f"PREFIX ex: <{EX}> # c\nDELETE WHERE {{ ?s ?p ?o }}"}}),
    ]  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--triples", type=int, default=3000)
    parser.add_argument("--timeout", type=float, default=5.0, help="the service's query deadline")
    parser.add_argument("--out", type=Path, default=REPO_ROOT / "docs/bench/sparql_abuse.json")
    args = parser.parse_args()

    listener = socket.create_server(("127.0.0.1", 0))
    listener.settimeout(0.0)
    listener_url = f"http://127.0.0.1:{listener.getsockname()[1]}/sparql"
    with tempfile.TemporaryDirectory(prefix="heritage-abuse-") as scratch:
        data = Path(scratch) / "data"
        serve = Serve(
            data,
            Path(scratch) / "serve.log",
            HERITAGE_EMBEDDED_WORKER="false",
            HERITAGE_SPARQL_TIMEOUT_SECONDS=str(args.timeout),
        )
        try:
            triples = "".join(f'<{EX}s{i}> <{EX}p> "{i}" .\n' for i in range(args.triples))
            with TripleStore.for_oxigraph(_store_url(data), timeout_seconds=60) as store:
                store.put_graph(f"{EX}g", triples.encode())
            time.sleep(1.0)
            start_rss = _rss_mb(store_pid(data))
            rows = []
            for name, method, request in attacks(listener_url):
                started = time.monotonic()
                answer = httpx.request(method, f"{serve.url}/sparql", timeout=60, **request)
                seconds = time.monotonic() - started

                def idle() -> bool:
                    try:
                        pid = store_pid(data)
                        before = cpu_seconds(pid)
                        time.sleep(0.2)
                        return cpu_seconds(pid) - before < 0.04
                    except (LookupError, FileNotFoundError):
                        return False

                idle_started = time.monotonic()
                wait_for(idle, timeout=30, what="an idle store")
                idle_after = time.monotonic() - idle_started
                rss = _rss_mb(store_pid(data))
                normal_started = time.monotonic()
                normal = httpx.get(f"{serve.url}/sparql", params={"query": NORMAL}, timeout=30)
                normal_ms = 1000 * (time.monotonic() - normal_started)
                problem = answer.json().get("type", "") if answer.status_code >= 400 else ""
                truncated = answer.headers.get("X-Result-Truncated") == "true"
                rows.append({
                    "attack": name,
                    "status": answer.status_code,
                    "problem": problem.rsplit("/", 1)[-1],
                    "seconds": round(seconds, 2),
                    "truncated": truncated,
                    "store_idle_after_s": round(idle_after, 2),
                    "store_rss_mb": round(rss, 1),
                    "rss_vs_start": round(rss / start_rss - 1, 3),
                    "normal_query_status": normal.status_code,
                    "normal_query_ms": round(normal_ms, 1),
                })  # fmt: skip
                print(
                    f"{name:<40} {answer.status_code} {rows[-1]['problem']:<18} "
                    f"{seconds:6.2f} s  idle after {idle_after:4.2f} s  RSS {rss:6.1f} MB "
                    f"({rows[-1]['rss_vs_start']:+.0%})  normal {normal.status_code} "
                    f"{normal_ms:5.1f} ms",
                    flush=True,
                )
            contacted = 0
            while True:
                try:
                    connection, _ = listener.accept()
                except BlockingIOError:
                    break
                contacted += 1
                connection.close()
        finally:
            serve.stop()
    # an answer is acceptable only when refused (4xx), cancelled (504), or answered within the
    # deadline with its rows cut at the limit (bounded work and memory)
    refused = all(
        400 <= row["status"] < 500
        or row["status"] == 504
        or (row["status"] == 200 and row["truncated"] and row["seconds"] < args.timeout)
        for row in rows
    )
    idle_in_2_s = all(row["store_idle_after_s"] <= 2.0 for row in rows)
    rss_ok = all(row["rss_vs_start"] <= 0.10 for row in rows)
    fast = all(row["normal_query_ms"] < 100 and row["normal_query_status"] == 200 for row in rows)
    summary = {
        "triples": args.triples,
        "deadline_s": args.timeout,
        "start_rss_mb": round(start_rss, 1),
        "listener_contacted": contacted,
        "every_attack_refused_cancelled_or_bounded": refused,
        "store_idle_within_2_s": idle_in_2_s,
        "rss_within_10_percent": rss_ok,
        "normal_query_under_100_ms": fast,
        "attacks": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(summary, indent=2) + "\n")
    print(
        f"\nrefused, cancelled or bounded: {refused}; store idle within 2 s: {idle_in_2_s}; "
        f"RSS within 10 %: {rss_ok}; normal query < 100 ms: "
        f"{fast}; the listener was contacted {contacted} time(s); start RSS {start_rss:.1f} MB"
    )


if __name__ == "__main__":
    main()
