"""Fixtures: a migrated database and blob store per backend, an app, API keys, real workers.

The embedded backend (SQLite + filesystem broker) always runs. When
HERITAGE_TEST_DATABASE_URL and HERITAGE_TEST_BROKER_URL are set, every backend-parametrised
test also runs against PostgreSQL and Redis, in a database created for this run.
"""

from __future__ import annotations

import os
import re
import secrets
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit, urlunsplit

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import create_engine, text
from sqlalchemy.engine import make_url

from service.app import create_app, make_audience_stores, make_triple_store
from service.db import Base, make_engine
from service.keys.models import Role
from service.keys.service import KeyService
from service.migrate import upgrade
from service.rdf import EmbeddedStoreProcess, OxigraphProcess, StoreChild
from service.settings import Settings
from tests.support.serve import REPO_ROOT, wait_for  # noqa: F401  (re-exported for tests)


def _broker_of_this_process(url: str) -> str:
    """The broker's Redis database for this pytest process: under pytest-xdist each worker
    (gw0, gw1, ...) counts down from the given database, so their queues and flushes never
    meet; without xdist, the given one."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    if not url or not worker.startswith("gw"):
        return url
    parts = urlsplit(url)
    database = int(parts.path.strip("/") or 0) - int(worker[2:])
    if database < 0:
        raise RuntimeError(f"{url}: too few Redis databases below it for xdist {worker}")
    return urlunsplit(parts._replace(path=f"/{database}"))


TEST_DATABASE_URL = os.environ.get("HERITAGE_TEST_DATABASE_URL", "")
TEST_BROKER_URL = _broker_of_this_process(os.environ.get("HERITAGE_TEST_BROKER_URL", ""))
BACKENDS = ["embedded"] + (["scaled"] if TEST_DATABASE_URL and TEST_BROKER_URL else [])

# Fast job timings so tests of recovery take seconds, not minutes.
FAST_JOB_TIMINGS = {
    "HERITAGE_JOB_HEARTBEAT_SECONDS": "0.5",
    "HERITAGE_JOB_STALE_SECONDS": "2",
    "HERITAGE_JOB_SWEEP_SECONDS": "0.5",
}


@dataclass
class Stack:
    backend: str
    env: dict[str, str]  # HERITAGE_* variables for child processes
    settings: Settings

    def child_env(self, **extra: str) -> dict[str, str]:
        base = {k: v for k, v in os.environ.items() if not k.startswith("HERITAGE_")}
        return {**base, **self.env, "PYTHONPATH": str(REPO_ROOT), **extra}


def _create_postgres_database(admin_url: str) -> tuple[str, Callable[[], None]]:
    name = f"heritage_test_{secrets.token_hex(4)}"
    admin = create_engine(admin_url, isolation_level="AUTOCOMMIT")
    with admin.connect() as conn:
        conn.execute(text(f'CREATE DATABASE "{name}"'))
    url = make_url(admin_url).set(database=name).render_as_string(hide_password=False)

    def drop() -> None:
        with admin.connect() as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()

    return url, drop


def _flush_redis(url: str) -> None:
    import redis

    client = redis.Redis.from_url(url)
    client.flushdb()
    client.close()


@pytest.fixture(scope="session", params=BACKENDS)
def stack(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Stack]:
    data_dir = tmp_path_factory.mktemp(f"data-{request.param}")
    # the embedded stack runs the store `heritage serve` embeds; the scaled one stands for
    # docker-compose, where Oxigraph's own server holds the data
    options: dict[str, Any] = {"timeout_seconds": 15, "union_default_graph": True}
    audiences: dict[str, StoreChild] = {}
    if request.param == "embedded":  # one server holds the audiences' datasets beside its own
        triple_store: StoreChild = EmbeddedStoreProcess(
            data_dir / "oxigraph", datasets=("public", "restricted"), **options
        )
    else:  # one `oxigraph serve` per dataset, as docker-compose runs them
        triple_store = OxigraphProcess(data_dir / "oxigraph", **options)
        for name in ("public", "restricted"):
            audiences[name] = OxigraphProcess(data_dir / f"oxigraph-{name}", **options)
    for server in (triple_store, *audiences.values()):
        server.start()
        request.addfinalizer(server.stop)
    env = {
        "HERITAGE_DATA_DIR": str(data_dir),
        "HERITAGE_SPARQL_URL": triple_store.url,
        **{f"HERITAGE_SPARQL_{name.upper()}_URL": s.url for name, s in audiences.items()},
        # tests that want an analysis ask for one (POST /scans/{id}/analyses); the automatic
        # one after ingest is tested against `heritage serve` with its defaults
        "HERITAGE_ANALYSIS_ON_INGEST": "false",
        **FAST_JOB_TIMINGS,
    }
    cleanup: Callable[[], None] = lambda: None  # noqa: E731
    if request.param == "scaled":
        database_url, cleanup = _create_postgres_database(TEST_DATABASE_URL)
        _flush_redis(TEST_BROKER_URL)
        env |= {"HERITAGE_DATABASE_URL": database_url, "HERITAGE_BROKER_URL": TEST_BROKER_URL}
    settings = Settings(**{k.removeprefix("HERITAGE_").lower(): v for k, v in env.items()})
    upgrade(settings.database_url)
    try:
        yield Stack(request.param, env, settings)
    finally:
        cleanup()


@pytest.fixture
def settings(stack: Stack) -> Iterator[Settings]:
    yield stack.settings
    engine = make_engine(stack.settings.database_url)
    with engine.begin() as conn:
        conn.execute(text("UPDATE objects SET made_from_id = NULL"))  # the chain refers to itself
        for table in reversed(Base.metadata.sorted_tables):
            conn.execute(table.delete())
    engine.dispose()
    shutil.rmtree(stack.settings.blob_root / "sha256", ignore_errors=True)
    for store in (
        make_triple_store(stack.settings),
        *make_audience_stores(stack.settings).values(),
    ):
        store.update("DROP SILENT ALL")
        store.close()


@pytest.fixture
def client(settings: Settings) -> Iterator[TestClient]:
    with TestClient(create_app(settings, sweep_jobs=False)) as test_client:
        yield test_client


@pytest.fixture
def session_factory(client: TestClient):  # type: ignore[no-untyped-def]
    return client.app.state.session_factory  # type: ignore[attr-defined]


@pytest.fixture
def api_keys(session_factory) -> dict[str, str]:  # type: ignore[no-untyped-def]
    """One active secret per role."""
    with session_factory() as session:
        secrets_by_role = {
            role.value: KeyService(session).issue(role.value, f"test {role}").secret
            for role in Role
        }
        session.commit()
    return secrets_by_role


@pytest.fixture
def auth(api_keys: dict[str, str]) -> Callable[[str], dict[str, str]]:
    return lambda role: {"Authorization": f"Bearer {api_keys[role]}"}


class WorkerProcess:
    """A real ``heritage worker`` in its own process group."""

    def __init__(
        self, stack: Stack, queues: str, log_path: Path, concurrency: int = 1, **env: str
    ) -> None:
        self.log_path = log_path
        self._log = open(log_path, "wb")  # noqa: SIM115
        self.process = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "service.cli",
                "worker",
                "--queues",
                queues,
                "--include",
                "tests.support.jobs",
                "--concurrency",
                str(concurrency),
            ],
            env=stack.child_env(**env),
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            cwd=REPO_ROOT,
        )
        self.wait_ready()

    def wait_ready(self, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"worker exited:\n{self.log_path.read_text()}")
            if b"ready." in self.log_path.read_bytes():
                return
            time.sleep(0.1)
        raise TimeoutError(f"worker not ready:\n{self.log_path.read_text()}")

    def kill(self) -> None:
        """SIGKILL the worker and its pool children: no chance to ack or clean up."""
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait()

    def stop(self) -> None:
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGTERM)
            try:
                self.process.wait(20)
            except subprocess.TimeoutExpired:
                self.kill()
        self._log.close()


@pytest.fixture(scope="session")
def worker(stack: Stack, tmp_path_factory: pytest.TempPathFactory) -> Iterator[WorkerProcess]:
    """A worker on the real queues, shared by the tests of one backend."""
    log = tmp_path_factory.mktemp("worker") / "worker.log"
    process = WorkerProcess(stack, "ingest,analysis,fabrication,similarity", log)
    yield process
    process.stop()


@pytest.fixture
def start_worker(stack: Stack, tmp_path: Path) -> Iterator[Callable[..., WorkerProcess]]:
    """``start_worker(queues, concurrency=1, **env)``: a worker on those queues, with extra
    variables."""
    started: list[WorkerProcess] = []

    def start(queues: str, concurrency: int = 1, **env: str) -> WorkerProcess:
        log = tmp_path / f"worker-{len(started)}.log"
        process = WorkerProcess(stack, queues, log, concurrency, **env)
        started.append(process)
        return process

    yield start
    for process in started:
        process.stop()


@pytest.fixture
def blob_files(settings: Settings) -> Callable[[], list[Path]]:
    """Every file in the blob store, staging included (to prove nothing is left behind)."""
    return lambda: sorted(p for p in settings.blob_root.rglob("*") if p.is_file())


_PARAMETERS = re.compile(r"\[(.*)\]$")


def backend_of(nodeid: str) -> str:
    """The backend a test runs on ("embedded", "scaled"), "" for a test on neither."""
    found = _PARAMETERS.search(nodeid)
    ids = found.group(1).split("-") if found else []
    return next((b for b in ("embedded", "scaled") if b in ids), "")


def backend_scope(nodeid: str) -> str:
    """A test's unit of work under xdist: its module and the backend it runs on. A worker
    then runs one backend's modules before the other's, as pytest orders them without
    xdist: grouped by module alone, each switch of backend rebuilt the session's stack
    (databases, stores, a worker process), dozens of times a run."""
    module, backend = nodeid.split("::", 1)[0], backend_of(nodeid)
    return f"{module}::{backend}" if backend else module


def _run_order(item: pytest.Item) -> tuple[int, int]:
    slow = item.get_closest_marker("slow") is not None
    return (0 if slow else 1, {"embedded": 0, "": 1, "scaled": 2}[backend_of(item.nodeid)])


@pytest.hookimpl(wrapper=True)  # after pytest has grouped the items by the stack's parameter
def pytest_collection_modifyitems(items: list[pytest.Item]) -> Iterator[None]:
    """The slow tests first, then the rest; within each, one backend's tests before the
    other's. xdist hands out modules in this order: the few long tests (servers, kills, the
    browser) start early rather than leave one process working alone at the end, and a
    process switches backends (rebuilding its stack) about twice."""
    yield
    items.sort(key=_run_order)  # stable: a module's tests stay in pytest's order


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_make_scheduler(config: pytest.Config, log: Any) -> Any:
    if config.getoption("dist") != "loadscope":
        return None
    from xdist.scheduler import LoadScopeScheduling

    class ByModuleAndBackend(LoadScopeScheduling):
        def _split_scope(self, nodeid: str) -> str:
            return backend_scope(nodeid)

    return ByModuleAndBackend(config, log)
