"""The app factory. Engines, the blob store and the broker client are made in the lifespan,
so importing this module connects to nothing."""

from __future__ import annotations

import gc
import logging
import threading
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import FastAPI
from fastapi.middleware.cors import CORSMiddleware
from fastapi.responses import JSONResponse, PlainTextResponse
from fastapi.staticfiles import StaticFiles
from sqlalchemy import text
from sqlalchemy.orm import Session, sessionmaker

from service import __version__
from service.access.levels import AUDIENCES, PRIVATE, PUBLIC, RESTRICTED
from service.analyses.routes import router as analyses_router
from service.assignments.routes import router as assignments_router
from service.audit import AuditMiddleware
from service.blobs import BlobStore
from service.body_limit import JsonBodyLimitMiddleware
from service.db import make_engine, make_session_factory, utcnow
from service.errors import PROBLEM_MEDIA_TYPE, install_problem_handlers
from service.fabrication.routes import router as fabrication_router
from service.graphs.repository import OutboxRepository
from service.graphs.sync import GraphSync
from service.http_habits import HttpHabitsMiddleware
from service.jobs.dispatch import JobDispatcher
from service.jobs.routes import router as jobs_router
from service.keys.routes import audit_router
from service.keys.routes import router as keys_router
from service.objects.routes import router as objects_router
from service.rdf.endpoints import DATASETS_PATH, UNIX_SCHEME
from service.rdf.store import StoreUnavailable, TripleStore
from service.restoration.routes import router as restoration_router
from service.scans.routes import router as scans_router
from service.settings import Settings, get_settings
from service.similarity.routes import router as similarity_router
from service.sparql.routes import router as sparql_router
from service.sweeper import JobSweeper
from service.timing import ServerTimingMiddleware
from service.vocabulary_routes import router as vocabulary_router
from service.web.account_pages import router as account_router
from service.web.pages import router as pages_router
from service.web.render import STATIC, error_page
from service.web.tool_pages import router as tools_router
from service.web.work_pages import router as work_router

log = logging.getLogger(__name__)


def _fill_empty_audiences(sync: GraphSync) -> None:
    try:
        sync.fill_empty_audiences()
    except Exception:  # the sweeper and `heritage rdf rebuild` remain
        log.warning("filling the audiences' datasets failed", exc_info=True)


def make_triple_store(settings: Settings) -> TripleStore:
    """The store's whole-collection dataset (what curators query; every graph in full)."""
    if not settings.sparql_url:
        raise RuntimeError("HERITAGE_SPARQL_URL is not set (heritage serve starts its own store)")
    return _store_at(settings.sparql_url)


def _store_at(url: str) -> TripleStore:
    if url.startswith("fuseki+"):
        return TripleStore.for_fuseki(url.removeprefix("fuseki+"))
    return TripleStore.for_oxigraph(url)


def audience_urls(settings: Settings) -> dict[int, str]:
    """The addresses of the datasets below the whole collection's, by level: as configured,
    else, for the embedded store (a socket), the datasets it holds beside its main one."""
    urls = {RESTRICTED: settings.sparql_restricted_url, PUBLIC: settings.sparql_public_url}
    if settings.sparql_url.startswith(UNIX_SCHEME):
        base = settings.sparql_url
        urls = {lvl: url or f"{base}{DATASETS_PATH}/{AUDIENCES[lvl]}" for lvl, url in urls.items()}
    return {level: url for level, url in urls.items() if url}


def make_audience_stores(settings: Settings) -> dict[int, TripleStore]:
    return {level: _store_at(url) for level, url in audience_urls(settings).items()}


def make_graph_sync(
    settings: Settings,
    store: TripleStore | None = None,
    sessions: sessionmaker[Session] | None = None,
) -> GraphSync:
    store = store or make_triple_store(settings)
    sessions = sessions or make_session_factory(make_engine(settings.database_url))
    return GraphSync(store, sessions, settings.base_iri, make_audience_stores(settings))


#: Every router of the API, in the order they are included.
ROUTERS = (
    scans_router, analyses_router, similarity_router, restoration_router, fabrication_router,
    jobs_router, keys_router, audit_router, objects_router, assignments_router, sparql_router,
    vocabulary_router,
)  # fmt: skip
#: The pages (service.web), after the API: the API's routes win wherever both could match.
WEB_ROUTERS = (pages_router, work_router, account_router, tools_router)


def create_app(settings: Settings | None = None, *, sweep_jobs: bool = True) -> FastAPI:
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        from service.queue import create_celery

        engine = make_engine(settings.database_url)
        app.state.settings = settings
        app.state.engine = engine
        app.state.session_factory = make_session_factory(engine)
        app.state.blobs = BlobStore(settings.blob_root)
        app.state.celery = create_celery(settings)
        app.state.dispatcher = JobDispatcher(app.state.celery, app.state.session_factory)
        app.state.triple_store = make_triple_store(settings)
        app.state.graph_sync = make_graph_sync(
            settings, app.state.triple_store, app.state.session_factory
        )
        # /sparql answers each caller from the dataset of their level (docs/access.md)
        app.state.sparql_datasets = app.state.graph_sync.datasets
        try:
            app.state.graph_sync.publish_vocabulary()
        except StoreUnavailable:
            log.warning("the triple store is unreachable; the vocabulary is not published yet")
        else:
            if not app.state.graph_sync.collection_is_empty():
                # a store from before the audiences' datasets: fill them, in the background
                threading.Thread(
                    target=_fill_empty_audiences, args=(app.state.graph_sync,), daemon=True
                ).start()
        app.state.sweeper = JobSweeper(app)
        if sweep_jobs:
            app.state.sweeper.start()
        # Everything imported so far lives as long as the process: keep it out of the cyclic
        # collector, whose full passes over it otherwise stall requests for tens of ms.
        gc.freeze()
        try:
            yield
        finally:
            app.state.sweeper.stopped.set()
            app.state.celery.close()
            for store in app.state.sparql_datasets.values():  # the whole collection's too
                await store.aclose()
            engine.dispose()

    app = FastAPI(
        title="Heritage 3D repository",
        version=__version__,
        summary="Scans of architectural ornament: upload, describe, analyse, fabricate.",
        lifespan=lifespan,
        docs_url=None,  # served by service.web.tool_pages from the vendored Swagger UI
        redoc_url=None,
    )
    app.add_middleware(HttpHabitsMiddleware)
    app.add_middleware(JsonBodyLimitMiddleware, max_bytes=settings.max_json_bytes)
    if settings.cors_origin_list:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origin_list,
            allow_methods=["GET", "HEAD", "POST", "PUT", "PATCH", "DELETE"],
            allow_headers=["Authorization", "Content-Type", "If-Match", "If-None-Match"],
            expose_headers=["ETag", "Link", "Location", "Server-Timing"],
        )
    app.add_middleware(AuditMiddleware)
    app.add_middleware(ServerTimingMiddleware)
    install_problem_handlers(app, html=error_page)
    for router in ROUTERS:
        app.include_router(router)
    for router in WEB_ROUTERS:
        app.include_router(router)
    app.mount("/static", StaticFiles(directory=STATIC), name="static")

    @app.get("/health", tags=["health"])
    def health() -> JSONResponse:
        """Liveness and readiness, part by part: the database answers and the blob store is
        writable (else a 503); the broker takes a connection, each dataset of the triple
        store answers, and no graph change has waited over ten minutes (else degraded)."""
        checks: dict[str, str] = {}
        try:
            with app.state.engine.connect() as conn:
                conn.execute(text("SELECT 1"))
            checks["database"] = "ok"
        except Exception as exc:
            checks["database"] = f"error: {type(exc).__name__}"
        checks["blob_store"] = app.state.blobs.writable()
        healthy = all(v == "ok" for v in checks.values())  # else nothing can be kept: a 503
        # Without the broker or the store the service still serves and takes writes (the
        # sweeper publishes the jobs, the outbox replays the graphs, later): degraded.
        checks["broker"] = _broker_check(app)
        broker_ok = checks["broker"] == "ok"
        store_ok = True
        for level, store in app.state.sparql_datasets.items():  # each audience's dataset
            answers = store.ping()
            store_ok &= answers
            name = "triple_store" if level == PRIVATE else f"triple_store_{AUDIENCES[level]}"
            checks[name] = "ok" if answers else "unreachable"
        outbox = _outbox_counts(app)
        checks["graph_outbox"] = _outbox_check(app)
        # dead letters and a stuck outbox need a person (`heritage rdf status`), but the
        # service still serves
        settled = not outbox.get("dead") and checks["graph_outbox"] == "ok"
        overall = "ok" if healthy and store_ok and settled and broker_ok else "degraded"
        return JSONResponse(
            {"status": overall, "checks": checks, "graph_outbox": outbox, "version": __version__},
            status_code=200 if healthy else 503,
        )

    @app.get("/metrics", tags=["health"], response_class=PlainTextResponse)
    def metrics() -> PlainTextResponse:
        """Prometheus text exposition: graph changes waiting for the triple store."""
        outbox = _outbox_counts(app)
        lines = [
            "# HELP heritage_graph_outbox_entries Graph changes not yet in the triple store.",
            "# TYPE heritage_graph_outbox_entries gauge",
            *(
                f'heritage_graph_outbox_entries{{state="{state}"}} {count}'
                for state, count in outbox.items()
            ),
        ]
        return PlainTextResponse("\n".join(lines) + "\n", media_type="text/plain; version=0.0.4")

    _add_problem_schema(app)
    return app


#: a graph change older than this still waiting: the outbox is stuck
OUTBOX_STUCK_SECONDS = 600.0


def _broker_check(app: FastAPI) -> str:
    """``ok`` when the broker takes a connection within two seconds."""
    try:
        with app.state.celery.connection_for_write() as connection:
            connection.ensure_connection(max_retries=1, timeout=2)
    except Exception as exc:
        return f"unreachable: {type(exc).__name__}"
    return "ok"


def _outbox_check(app: FastAPI) -> str:
    try:
        with app.state.session_factory() as session:
            oldest = OutboxRepository(session).oldest_pending()
    except Exception:  # the database check reports the cause
        return "unknown"
    if oldest is not None and (utcnow() - oldest).total_seconds() > OUTBOX_STUCK_SECONDS:
        return f"stuck: a change has waited since {oldest.isoformat(timespec='seconds')}"
    return "ok"


def _outbox_counts(app: FastAPI) -> dict[str, int]:
    """Pending and dead graph changes; empty when the database cannot say."""
    try:
        with app.state.session_factory() as session:
            return OutboxRepository(session).counts()
    except Exception:  # the database check of /health reports the cause
        return {}


def _add_problem_schema(app: FastAPI) -> None:
    original = app.openapi

    def openapi() -> dict[str, object]:
        if app.openapi_schema:
            return app.openapi_schema
        schema = original()
        components = schema.setdefault("components", {})
        components.setdefault("schemas", {})["Problem"] = {
            "type": "object",
            "description": "RFC 9457 problem details",
            "properties": {
                "type": {"type": "string"},
                "title": {"type": "string"},
                "status": {"type": "integer"},
                "detail": {"type": "string"},
                "instance": {"type": "string"},
            },
            "required": ["type", "title", "status", "detail"],
        }
        # an API key as a bearer token, so /docs can authorise; reads work without one
        components["securitySchemes"] = {
            "apiKey": {"type": "http", "scheme": "bearer", "description": "An API key"}
        }
        schema["security"] = [{"apiKey": []}, {}]
        _document_problems(schema)
        for unused in ("HTTPValidationError", "ValidationError"):  # replaced by Problem
            components["schemas"].pop(unused, None)
        app.openapi_schema = schema
        return schema

    app.openapi = openapi  # type: ignore[method-assign]


def _uses(dependant: Any, call: Any) -> bool:
    return any(d.call is call or _uses(d, call) for d in dependant.dependencies)


def _document_problems(schema: dict[str, Any]) -> None:
    """The refusals as the problem documents they are (service.errors), in each operation's
    OpenAPI entry: its 422 (FastAPI describes a validation error of its own shape), and the
    refusals every route of a kind can give, so a client generated from the schema expects
    them: a 400 where a body is read (a body that is not JSON), a 401 and 403 where an API key
    is read (a bad key, a key of the wrong role)."""
    from fastapi.routing import APIRoute

    from service.deps import current_key

    keyed = {
        (route.path, method.lower())
        for router in ROUTERS
        for route in router.routes
        if isinstance(route, APIRoute) and _uses(route.dependant, current_key)
        for method in route.methods or ()
    }
    problem = {PROBLEM_MEDIA_TYPE: {"schema": {"$ref": "#/components/schemas/Problem"}}}
    reasons = {
        "400": "The body could not be parsed (a problem document)",
        "401": "No valid API key (a problem document)",
        "403": "The key's role may not do this (a problem document)",
    }
    for path, operations in schema.get("paths", {}).items():
        for method, operation in operations.items():
            answers = operation.setdefault("responses", {})
            if "422" in answers:
                answers["422"]["content"] = problem
                answers["422"]["description"] = "The request is not valid (a problem document)"
            codes = (["400"] if "requestBody" in operation else []) + (
                ["401", "403"] if (path, method) in keyed else []
            )
            for code in codes:
                answers.setdefault(code, {"description": reasons[code], "content": problem})
