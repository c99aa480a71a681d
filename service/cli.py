"""``heritage``: run the service, run workers, migrate the database, manage API keys."""

from __future__ import annotations

import argparse
import logging
import os
import signal
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from service.settings import Settings, get_settings

if TYPE_CHECKING:
    from fastapi import FastAPI

    from service.graphs.sync import GraphSync

log = logging.getLogger("heritage")
STORE_DEADLINE_SLACK_SECONDS = 5.0


def served_base_iri(host: str, port: int) -> str:
    """The base IRI of a server bound to ``host:port`` (a wildcard address names this host's
    loopback, an IPv6 address goes in brackets)."""
    if host in ("0.0.0.0", ""):
        host = "127.0.0.1"
    elif host == "::":
        host = "::1"
    if ":" in host:
        host = f"[{host}]"
    return f"http://{host}:{port}/"


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    from service.access.levels import AUDIENCES
    from service.app import create_app
    from service.migrate import upgrade
    from service.rdf.embedded import EmbeddedStoreProcess
    from service.rdf.supervisor import StoreSupervisor

    if "HERITAGE_BASE_IRI" not in os.environ:  # the IRIs name where this server answers
        os.environ["HERITAGE_BASE_IRI"] = served_base_iri(args.host, args.port)
        get_settings.cache_clear()
    settings = get_settings()
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    if args.migrate or settings.database_url.startswith("sqlite"):
        upgrade(settings.database_url)
    triple_store = None
    if not settings.sparql_url:
        # The embedded triple store: Oxigraph's engine in a child on a private Unix socket
        # (oxigraph serve has no authentication), its data under data/oxigraph.
        triple_store = EmbeddedStoreProcess(
            settings.oxigraph_dir,
            # /sparql's deadline decides (a 504, and closing the answer stops the store's
            # work); the store's own is the backstop for other clients
            timeout_seconds=settings.sparql_timeout_seconds + STORE_DEADLINE_SLACK_SECONDS,
            union_default_graph=True,  # researchers query the whole collection by default
            # the collection as anyone and as any key may see it (service.app.audience_urls)
            datasets=tuple(AUDIENCES.values()),
        )
        triple_store.start()
        settings = settings.model_copy(update={"sparql_url": triple_store.url})
        os.environ["HERITAGE_SPARQL_URL"] = triple_store.url  # inherited by the worker child
        _store_address_file(settings).write_text(triple_store.url + "\n")  # for `heritage rdf`
    workers = _start_embedded_workers(args, settings) if settings.embedded_worker else []
    app = create_app(settings)
    supervisor = None
    if triple_store is not None:
        supervisor = StoreSupervisor(triple_store, on_restart=lambda: _store_back(app)).start()
        app.state.runaway_query_handler = supervisor.recycle
    # uvicorn re-raises the SIGTERM it shut down on, under the handler it found: with the
    # default one the process died there, and the cleanup below (the worker's warm shutdown,
    # the store's orderly stop) never ran on `docker stop` or `kill`.
    signal.signal(signal.SIGTERM, _exit_on_signal)
    try:
        uvicorn.run(
            app,
            host=args.host,
            port=args.port,
            log_level=args.log_level.lower(),
            timeout_graceful_shutdown=10,
        )
    finally:
        if triple_store is not None:  # first: nothing may use the store from now on
            _store_address_file(settings).unlink(missing_ok=True)
        for worker in workers:
            _stop(worker)
        if supervisor is not None:
            supervisor.stop()
        if triple_store is not None:
            triple_store.stop()
    return 0


def _exit_on_signal(signum: int, frame: object) -> None:
    raise SystemExit(128 + signum)


def _store_address_file(settings: Settings) -> Path:
    return settings.data_dir / "store.address"


def _with_store(settings: Settings) -> Settings | None:
    """The settings with the triple store to use: ``HERITAGE_SPARQL_URL``, else the embedded
    store of a `heritage serve` running on the same data directory (its address file)."""
    if settings.sparql_url:
        return settings
    address = _store_address_file(settings)
    if address.is_file():
        return settings.model_copy(update={"sparql_url": address.read_text().strip()})
    print(
        "error: no triple store: start `heritage serve` on this data directory, or set "
        "HERITAGE_SPARQL_URL to the store the service uses",
        file=sys.stderr,
    )
    return None


def _store_back(app: FastAPI) -> None:
    """The embedded store restarted: put back the vocabulary (should the store be new) and
    push the graph changes written while it was down, without waiting for their backoff."""
    sync = getattr(app.state, "graph_sync", None)
    if sync is not None:
        sync.publish_vocabulary()
        pending = sync.replay()
        log.warning("graph changes replayed after the store restart; %d still pending", pending)


def _start_embedded_workers(
    args: argparse.Namespace, settings: Settings
) -> list[subprocess.Popen[bytes]]:
    """A worker process per group of queues (service.jobs.kinds.EMBEDDED_WORKER_GROUPS)."""
    from service.jobs.kinds import EMBEDDED_WORKER_GROUPS

    started = []
    for group, queues in EMBEDDED_WORKER_GROUPS.items():
        concurrency = getattr(settings, f"embedded_{group}_concurrency")
        command = [sys.executable, "-m", "service.cli", "worker", "--log-level", args.log_level]
        command += ["--queues", ",".join(queues), "--concurrency", str(concurrency)]
        for module in args.include or ():
            command += ["--include", module]
        env = {**os.environ, "HERITAGE_PARENT_PID": str(os.getpid())}
        log.info("starting the embedded %s worker: %s", group, " ".join(command))
        started.append(subprocess.Popen(command, env=env))
    return started


def _stop(process: subprocess.Popen[bytes], grace_seconds: float = 30.0) -> None:
    """Warm shutdown first (the running task may finish), then kill; an unfinished job is
    picked up again after the next start, because its heartbeat stops."""
    from service.rdf.child import terminate

    terminate(process, grace_seconds)


def _worker(args: argparse.Namespace) -> int:
    # One BLAS thread per pool process: the sparse eigensolves of segmentation ran 2-6x
    # slower with OpenBLAS threads fighting the other jobs for two cores. Set before numpy
    # is first imported (the task modules import it).
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    settings = get_settings()
    concurrency = args.concurrency or settings.worker_concurrency
    # numba's threads shared out between the pool processes: with 2 processes of 2 threads
    # on 2 cores, fanned-out SIFT-flow alignments took 2-3x longer (docs/performance.md)
    os.environ.setdefault("NUMBA_NUM_THREADS", str(max(1, (os.cpu_count() or 1) // concurrency)))
    from service.jobs.kinds import QUEUES
    from workers.celery_app import app

    if settings.worker_nice:
        os.nice(settings.worker_nice)  # inherited by the pool processes
    argv = [
        "worker",
        f"--loglevel={args.log_level}",
        f"--concurrency={concurrency}",
        f"--queues={args.queues or ','.join(QUEUES)}",
        "--pool=prefork",
        "--without-mingle",
        "--without-gossip",
        f"--hostname=heritage-{os.getpid()}@%h",
    ]
    for module in args.include or ():
        argv.append(f"--include={module}")
    app.worker_main(argv)
    return 0


def _migrate(args: argparse.Namespace) -> int:
    from service.migrate import upgrade

    upgrade(get_settings().database_url, args.revision)
    print(f"database at {args.revision}")
    return 0


def _keys(args: argparse.Namespace) -> int:
    from service.db import make_engine, make_session_factory
    from service.errors import AppError
    from service.keys.service import KeyService
    from service.migrate import upgrade

    settings = get_settings()
    if settings.database_url.startswith("sqlite"):
        upgrade(settings.database_url)  # the embedded database may not exist yet
    sessions = make_session_factory(make_engine(settings.database_url))
    with sessions() as session:
        service = KeyService(session)
        try:
            if args.keys_command == "create":
                issued = service.issue(args.role, args.name)
                session.commit()
                print(issued.secret)
                print(
                    f"created {issued.key.role} key {issued.key.id} (shown once)", file=sys.stderr
                )
            elif args.keys_command == "list":
                for key in service.list():
                    state = "revoked" if key.revoked_at else "active"
                    print(f"{key.id}  hk_{key.prefix}_…  {key.role:<10} {state:<8} {key.name}")
            else:
                key = service.revoke(args.key_id)
                session.commit()
                print(f"revoked {key.id}")
        except AppError as exc:
            print(f"error: {exc.detail}", file=sys.stderr)
            return 2
    return 0


def _rdf(args: argparse.Namespace) -> int:
    from service.app import make_graph_sync
    from service.graphs.repository import OutboxRepository
    from service.migrate import upgrade

    found = _with_store(get_settings())
    if found is None:
        return 2
    settings = found
    if settings.database_url.startswith("sqlite"):
        upgrade(settings.database_url)
    sync = make_graph_sync(settings)
    if args.rdf_command == "rebuild":
        report = sync.rebuild()
        print(
            f"rebuilt {report.written} graphs from the database; {len(report.refused)} refused "
            f"by the store (their old content kept); {report.removed} stale graph(s) removed"
        )
        for iri, why in report.refused:
            print(f"refused {iri}: {why}", file=sys.stderr)
        return 1 if report.refused else 0
    if args.rdf_command == "status":
        return _rdf_status(sync)
    if args.rdf_command == "retry":
        with sync.sessions() as session:
            revived = OutboxRepository(session).revive()
            session.commit()
        print(f"{revived} dead letter(s) made live again")
    print(f"{sync.replay()} graph change(s) still pending")
    return 0


def _rdf_status(sync: GraphSync) -> int:
    """Every outbox entry not yet in the store: live ones with their next attempt, dead ones
    with the store's last answer. Exit 1 when there are dead letters."""
    from service.graphs.repository import OutboxRepository  # the CLI imports lazily

    with sync.sessions() as session:
        outbox = OutboxRepository(session)
        counts = outbox.counts()
        print(f"{counts['pending']} pending, {counts['dead']} dead")
        for entry in outbox.pending(limit=1000):
            due = "now"
            if entry.next_attempt_at is not None:
                due = entry.next_attempt_at.isoformat(timespec="seconds")
            print(
                f"pending  {entry.subject_kind:<10} {entry.subject_id}  attempts {entry.attempts}"
                f"  next {due}  {entry.last_error or ''}".rstrip()
            )
        for entry in outbox.dead(limit=1000):
            print(
                f"dead     {entry.subject_kind:<10} {entry.subject_id}  attempts {entry.attempts}"
                f"  {entry.last_error or ''}".rstrip()
            )
    return 1 if counts["dead"] else 0


def _import(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from service.app import make_graph_sync
    from service.db import make_engine, make_session_factory
    from service.migrate import upgrade
    from service.objects.importer import plan_import, run_import

    settings = get_settings()
    if settings.database_url.startswith("sqlite"):
        upgrade(settings.database_url)
    sessions = make_session_factory(make_engine(settings.database_url))
    with open(args.file, newline="", encoding="utf-8-sig") as f, sessions() as session:
        plan = plan_import(session, f)
    for problem in plan.problems:
        print(f"{args.file}: {problem}", file=sys.stderr)
    print(
        f"{len(plan.rows)} to import, {plan.unchanged} already imported, "
        f"{len(plan.problems)} problem(s)"
    )
    if not plan.ok:
        return 1
    if args.dry_run or not plan.rows:
        return 0
    found = _with_store(settings)
    if found is None:
        return 2
    sync = make_graph_sync(found, sessions=sessions)
    with tqdm(total=len(plan.rows), unit="record", file=sys.stderr) as bar:
        result = run_import(sessions, sync, plan, progress=bar.update)
    print(f"imported {result.created} record(s); {result.graphs_pending} graph(s) pending")
    return 0


def _blobs(args: argparse.Namespace) -> int:
    from service.blobs import BlobStore
    from service.db import make_engine, make_session_factory
    from service.scans.repository import ScanRepository

    settings = get_settings()
    sessions = make_session_factory(make_engine(settings.database_url))

    def in_use(hashes: set[str]) -> set[str]:
        with sessions() as session:
            return ScanRepository(session).hashes_in_use(hashes)

    def live_queries() -> set[str]:
        with sessions() as session:
            return ScanRepository(session).live_search_meshes()

    removed = BlobStore(settings.blob_root).collect_garbage(
        in_use, older_than_seconds=args.older_than_hours * 3600, live_queries=live_queries
    )
    print(f"removed {len(removed)} unreferenced blob(s)")
    return 0


def _check(args: argparse.Namespace) -> int:
    from service.app import make_graph_sync
    from service.blobs import BlobStore
    from service.consistency import check_consistency

    found = _with_store(get_settings())
    if found is None:
        return 2
    logging.getLogger("httpx").setLevel(logging.WARNING)  # not a line per request
    sync = make_graph_sync(found)
    report = check_consistency(
        sync.sessions,
        BlobStore(found.blob_root),
        sync.datasets,
        found.base_iri,
        settled=args.settled,
    )
    print("\n".join(report.lines()))
    return 0 if report.ok else 1


def _demo(args: argparse.Namespace) -> int:
    from demo import CURATOR_HINT, DemoError, load_demo

    key = (args.key or os.environ.get("HERITAGE_API_KEY", "")).strip()
    if not key:
        print(f"error: loading the demo needs a curator API key: {CURATOR_HINT}", file=sys.stderr)
        return 2
    logging.getLogger("httpx").setLevel(logging.WARNING)  # not a line per request
    try:
        summary = load_demo(args.url, key, limit=args.limit, progress=not args.no_progress)
    except DemoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(summary)
    return 0


def _positive(value: str) -> int:
    number = int(value)
    if number < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, not {number}")
    return number


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="heritage", description=__doc__)
    parser.add_argument(
        "--log-level", default="INFO", choices=["DEBUG", "INFO", "WARNING", "ERROR"]
    )
    sub = parser.add_subparsers(dest="command", required=True)

    serve = sub.add_parser("serve", help="run the API (and, embedded, its worker)")
    serve.add_argument("--host", default="127.0.0.1")
    serve.add_argument("--port", type=int, default=8000)
    serve.add_argument(
        "--migrate",
        action="store_true",
        help="migrate a PostgreSQL database first (SQLite always is)",
    )
    serve.add_argument("--include", action="append", help=argparse.SUPPRESS)
    serve.set_defaults(handler=_serve)

    worker = sub.add_parser("worker", help="run a Celery worker against HERITAGE_BROKER_URL")
    worker.add_argument("--concurrency", type=int, default=0)
    worker.add_argument("--queues", default="", help="comma-separated; default: all")
    worker.add_argument("--include", action="append", help="extra task modules to load")
    worker.set_defaults(handler=_worker)

    migrate = sub.add_parser("migrate", help="apply database migrations")
    migrate.add_argument("revision", nargs="?", default="head")
    migrate.set_defaults(handler=_migrate)

    keys = sub.add_parser("keys", help="manage API keys")
    keys_sub = keys.add_subparsers(dest="keys_command", required=True)
    create = keys_sub.add_parser("create", help="print a new key")
    create.add_argument(
        "--role", required=True, choices=["curator", "researcher", "fabricator", "admin"]
    )
    create.add_argument("--name", default="")
    keys_sub.add_parser("list")
    revoke = keys_sub.add_parser("revoke")
    revoke.add_argument("key_id")
    keys.set_defaults(handler=_keys)

    rdf = sub.add_parser("rdf", help="the triple store's copy of the collection")
    rdf_sub = rdf.add_subparsers(dest="rdf_command", required=True)
    rdf_sub.add_parser("rebuild", help="regenerate every graph from the database")
    rdf_sub.add_parser("replay", help="push graph changes the store has not taken yet")
    rdf_sub.add_parser("status", help="list graph changes pending or dead (exit 1 if any dead)")
    rdf_sub.add_parser("retry", help="make dead graph changes live again and replay them")
    rdf.set_defaults(handler=_rdf)

    blobs = sub.add_parser("blobs", help="the blob store")
    blobs_sub = blobs.add_subparsers(dest="blobs_command", required=True)
    gc = blobs_sub.add_parser("gc", help="delete blobs no scan or job file refers to")
    gc.add_argument("--older-than-hours", type=float, default=1.0)
    blobs.set_defaults(handler=_blobs)

    check = sub.add_parser(
        "check",
        help="compare rows, blobs, jobs and the store's graphs (exit 1 on a problem)",
    )
    check.add_argument(
        "--settled",
        action="store_true",
        help="no work is under way: an unfinished job or an unpushed graph is a problem too",
    )
    check.set_defaults(handler=_check)

    importer = sub.add_parser("import", help="import records from a CSV spreadsheet")
    importer.add_argument("file")
    importer.add_argument(
        "--dry-run",
        action="store_true",
        help="check every row and print the problems; write nothing",
    )
    importer.set_defaults(handler=_import)

    demo = sub.add_parser(
        "demo", help="load a demo collection (~60 objects) into a running service over HTTP"
    )
    demo.add_argument("--url", default="http://127.0.0.1:8000", help="the running service")
    demo.add_argument("--key", help="a curator API key (default: $HERITAGE_API_KEY)")
    demo.add_argument("--limit", type=_positive, help="load only the first N objects")
    demo.add_argument("--no-progress", action="store_true", help="no progress bar")
    demo.set_defaults(handler=_demo)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    # Worker log level follows --log-level; put it before the sub-command or after it.
    raw = list(sys.argv[1:] if argv is None else argv)
    if "--log-level" in raw[1:] and raw[0] != "--log-level":
        i = raw.index("--log-level")
        raw = raw[i : i + 2] + raw[:i] + raw[i + 2 :]
    args = build_parser().parse_args(raw)
    logging.basicConfig(
        level=args.log_level, format="%(asctime)s %(levelname)s %(name)s: %(message)s"
    )
    return int(args.handler(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
