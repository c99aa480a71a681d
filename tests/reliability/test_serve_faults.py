"""Faults of the whole service, as `heritage serve` runs: real processes, real HTTP.

Each case ends with the consistency check (`service.consistency`) once the service has
recovered by itself: every upload that was answered 201 is there and ready, nothing is half
written, every job ended, every graph in every dataset is as the rows say; what the faults
left (a stray staging file, an upload cut mid-stream) is collectable and goes with
`heritage blobs gc`.
"""

from __future__ import annotations

import io
import os
import signal
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
import trimesh

from bench.bench_collection import write_collection
from service.migrate import upgrade
from tests.reliability import services
from tests.reliability.support import assert_consistent, consistency
from tests.support.serve import Serve, store_pid, wait_for

#: the same IRIs whichever port a restarted service gets
BASE_IRI = "https://collection.example/"
#: the analyses a kill catches are the worker-kill suite's (test_worker_kills.py): here each
#: upload is ingested only, so the service settles in seconds
QUICK = {
    "HERITAGE_JOB_HEARTBEAT_SECONDS": "0.5",
    "HERITAGE_JOB_STALE_SECONDS": "2",
    "HERITAGE_ANALYSIS_ON_INGEST": "false",
    "HERITAGE_BASE_IRI": BASE_IRI,
}
IMPORT_ROWS = 300


def sphere_ply(n: int) -> bytes:
    """A small mesh of its own bytes for each n."""
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=10.0 + n)
    return mesh.export(file_type="ply")  # type: ignore[no-any-return]


class SlowFile(io.BytesIO):
    """An upload that takes a few seconds to send, so a kill lands mid-stream."""

    def read(self, size: int | None = -1) -> bytes:
        time.sleep(0.5)  # 4 KiB every half second: 10 s or more for these meshes
        return super().read(min(size or 4096, 4096) if size and size > 0 else 4096)


@pytest.fixture(scope="module")
def private_services() -> Iterator[tuple[services.PrivatePostgres, services.PrivateRedis]]:
    why = services.available()
    if why:
        pytest.skip(why)
    postgres, redis = services.PrivatePostgres(), services.PrivateRedis()
    yield postgres, redis
    redis.stop()
    postgres.stop()


@pytest.fixture(params=["embedded", "scaled"])
def stack_env(request: pytest.FixtureRequest) -> dict[str, str]:
    """The embedded default, or PostgreSQL and Redis of the test's own (a fresh database)."""
    if request.param == "embedded":
        return dict(QUICK)
    return _scaled_env(*request.getfixturevalue("private_services"))


def _scaled_env(postgres: services.PrivatePostgres, redis: services.PrivateRedis) -> dict[str, str]:
    name = f"faults_{os.getpid()}_{int(time.monotonic() * 1000)}"
    services._as_postgres(
        str(services.PG_BIN / "createdb"), "-h", str(postgres.dir), "-p", str(postgres.port),
        "-U", "postgres", name,
    )  # fmt: skip
    database_url = postgres.url.rsplit("/", 1)[0] + f"/{name}"
    upgrade(database_url)  # as `heritage migrate` before the first start
    return {
        **QUICK,
        "HERITAGE_DATABASE_URL": database_url,
        "HERITAGE_BROKER_URL": redis.url,
        "HERITAGE_EMBEDDED_WORKER": "true",
    }


def _upload(serve: Serve, key: dict[str, str], n: int, slow: bool = False) -> httpx.Response:
    body: Any = SlowFile(sphere_ply(n)) if slow else sphere_ply(n)
    return httpx.post(
        f"{serve.url}/scans",
        headers=key,
        timeout=60,
        files={"file": (f"sphere-{n}.ply", body, "application/octet-stream")},
    )


def _other_store(data: Path, than: int) -> int | None:
    try:
        pid = store_pid(data)
    except LookupError:  # between the old and the new
        return None
    return pid if pid != than else None


def _settled(serve: Serve) -> None:
    def settled() -> bool:  # every job ended, every change pushed; the graphs compared after
        return consistency(serve.settings(), graphs=False).ok

    wait_for(settled, timeout=180, interval=1.0, what="the service to settle")


def _ready(serve: Serve, scan_id: str) -> None:
    scan = httpx.get(f"{serve.url}/scans/{scan_id}", timeout=10)
    assert scan.status_code == 200, (scan_id, scan.text)
    assert scan.json()["status"] == "ready", scan.json()


@pytest.mark.slow
def test_serve_killed_during_uploads_and_an_import(
    stack_env: dict[str, str], tmp_path: Path
) -> None:
    data = tmp_path / "data"
    serve = Serve(data, tmp_path / "serve.log", **stack_env)
    curator = serve.key("curator")
    sheet = tmp_path / "collection.csv"
    write_collection(sheet, IMPORT_ROWS)
    answers: dict[str, Any] = {}

    def send(name: str, call: Any) -> None:
        try:
            answers[name] = call()
        except httpx.HTTPError as exc:  # the service died under it
            answers[name] = exc

    calls = {
        f"upload-{n}": (lambda n=n: _upload(serve, curator, n, slow=n % 2 == 1)) for n in range(6)
    }
    calls["import"] = lambda: httpx.post(
        f"{serve.url}/objects/import",
        headers=curator | {"Content-Type": "text/csv"},
        content=sheet.read_bytes(),
        timeout=120,
    )
    threads = [threading.Thread(target=send, args=item) for item in calls.items()]
    for thread in threads:
        thread.start()
    try:
        time.sleep(0.7)
        first = store_pid(data)
        os.kill(first, signal.SIGKILL)  # the store first; the service restarts it
        restarted = wait_for(lambda: _other_store(data, first), timeout=30, what="a new store")
        os.kill(int(restarted), signal.SIGKILL)  # type: ignore[call-overload]
    finally:
        serve.kill()  # then everything at once: a power cut
    for thread in threads:
        thread.join(70)
    answered = {name: r for name, r in answers.items() if isinstance(r, httpx.Response)}
    assert any(isinstance(r, httpx.HTTPError) for r in answers.values()), answers  # cut mid-way
    for name, response in answered.items():
        assert response.status_code < 500, (name, response.text)

    again = Serve(data, tmp_path / "serve.log", **stack_env)
    try:
        for name, response in answered.items():
            if name.startswith("upload") and response.status_code == 201:
                wait_for(
                    lambda r=response: (
                        httpx.get(f"{again.url}/scans/{r.json()['id']}").json()["status"]
                        != "pending"
                    ),
                    timeout=120,
                    what=name,
                )
                _ready(again, response.json()["id"])
        # the import is re-sent, as its answer says one may: the rows it wrote are skipped
        resent = httpx.post(
            f"{again.url}/objects/import",
            headers=curator | {"Content-Type": "text/csv"},
            content=sheet.read_bytes(),
            timeout=300,
        )
        assert resent.status_code in (200, 201), resent.text
        resumed = resent.json()
        assert resumed.get("created", 0) + resumed["unchanged"] == IMPORT_ROWS, resumed
        objects = httpx.get(f"{again.url}/objects", params={"limit": 1}, headers=curator).json()
        assert objects["total"] == IMPORT_ROWS
        # and the uploads the kill cut off are sent again too
        for n in range(6):
            assert _upload(again, curator, n).status_code in (200, 201)
        _settled(again)
        assert_consistent(again.settings(), collect=True)
    finally:
        again.stop()


@pytest.mark.slow
def test_redis_and_postgres_restarted_under_load(
    private_services: tuple[services.PrivatePostgres, services.PrivateRedis], tmp_path: Path
) -> None:
    """Uploads and reads go on while Redis is killed (it keeps nothing: every queued message
    is lost) and restarted, then PostgreSQL crashes and restarts. A request the outage
    catches is a 503, never a 500; afterwards every upload answered 201 is ingested (the
    sweeper republishes what the broker lost)."""
    postgres, redis = private_services
    serve = Serve(tmp_path / "data", tmp_path / "serve.log", **_scaled_env(postgres, redis))
    try:
        curator = serve.key("curator")
        answers: list[int | str] = []
        created: list[str] = []
        stop = threading.Event()

        def load() -> None:
            n = 100
            while not stop.is_set():
                try:
                    response = _upload(serve, curator, n)
                    answers.append(response.status_code)
                    if response.status_code == 201:
                        created.append(response.json()["id"])
                    for scan_id in created[-3:]:
                        read = httpx.get(f"{serve.url}/scans/{scan_id}", timeout=10)
                        answers.append(read.status_code)
                except httpx.HTTPError as exc:
                    answers.append(type(exc).__name__)
                n += 1

        loader = threading.Thread(target=load)
        loader.start()
        time.sleep(2)
        redis.kill_and_restart(down_seconds=1.5)
        time.sleep(2)
        postgres.restart()
        time.sleep(3)
        stop.set()
        loader.join(60)
        errors = [a for a in answers if not isinstance(a, int) or a >= 500]
        assert all(a == 503 for a in errors), errors  # the outage said so, nothing crashed
        assert len(created) >= 5, answers
        for scan_id in created:
            wait_for(
                lambda s=scan_id: httpx.get(f"{serve.url}/scans/{s}").json()["status"] != "pending",
                timeout=120,
                what=f"scan {scan_id}",
            )
            _ready(serve, scan_id)
        _settled(serve)
        report = assert_consistent(serve.settings(), collect=True)
        assert report.counted["scans"] >= len(created)
    finally:
        serve.stop()


def _mount(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["mount", *args], capture_output=True, text=True, timeout=30)


@pytest.fixture
def blob_volume(tmp_path: Path) -> Iterator[Path]:
    """The blob store on a volume of its own (a tmpfs), which the test can make read-only."""
    volume = tmp_path / "data" / "blobs"
    volume.mkdir(parents=True)
    mounted = _mount("-t", "tmpfs", "-o", "size=256m", "tmpfs", str(volume))
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a volume here: {mounted.stderr.strip()}")
    yield volume
    _mount("-o", "remount,rw", str(volume))
    subprocess.run(["umount", "-l", str(volume)], capture_output=True, timeout=30)


@pytest.mark.slow
def test_a_read_only_blob_store(
    stack_env: dict[str, str], blob_volume: Path, tmp_path: Path
) -> None:
    serve = Serve(tmp_path / "data", tmp_path / "serve.log", **stack_env)
    try:
        curator = serve.key("curator")
        first = _upload(serve, curator, 1)
        assert first.status_code == 201, first.text
        scan_id = first.json()["id"]
        _settled(serve)  # its ingest and analysis have written their files
        assert _mount("-o", "remount,ro", str(blob_volume)).returncode == 0

        refused = _upload(serve, curator, 2)
        assert refused.status_code == 503, refused.text
        assert refused.headers["content-type"].startswith("application/problem+json")
        assert str(blob_volume) not in refused.text and "/tmp" not in refused.text
        health = httpx.get(f"{serve.url}/health", timeout=10)
        assert health.status_code == 503 and health.json()["checks"]["blob_store"] != "ok"
        # what is stored still reads
        stored = httpx.get(f"{serve.url}/scans/{scan_id}/file", timeout=10)
        assert stored.status_code == 200 and stored.content == sphere_ply(1)
        assert httpx.get(f"{serve.url}/scans", timeout=10).json()["total"] == 1

        assert _mount("-o", "remount,rw", str(blob_volume)).returncode == 0
        again = _upload(serve, curator, 2)
        assert again.status_code == 201, again.text
        _settled(serve)
        _ready(serve, again.json()["id"])
        assert_consistent(serve.settings(), collect=True)
    finally:
        serve.stop()
