"""What visibility costs (access issue): `GET /scans` and `GET /objects` pages at 100,000
objects and 100,000 scans, anonymous, with the filter on and off, side by side in one run.

"Off" is the service as it was before visibility: the session carries no viewer, so neither
the query filter (service.access.gate) nor the record's projection (withheld fields, the scans
one may see) runs. "On" is an anonymous caller. Both alternate, request by request, on the
same database, through the app in process (ASGI, no network), so the machine's noise falls on
both alike. 10 % of the rows are restricted and 5 % private.

    python bench/bench_visibility.py [--rows 100000] [--repeat 40] [--backends sqlite,postgresql]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any
from unittest import mock

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from fastapi.testclient import TestClient  # noqa: E402
from sqlalchemy import create_engine, insert, text  # noqa: E402

from service.app import create_app  # noqa: E402
from service.migrate import upgrade  # noqa: E402
from service.objects.models import HeritageObject, ObjectScan  # noqa: E402
from service.scans.models import Scan  # noqa: E402
from service.settings import Settings  # noqa: E402

PAGES = [
    ("/scans", {"limit": 50}),
    ("/scans", {"limit": 50, "offset": 50_000}),
    ("/objects", {"limit": 50}),
    ("/objects", {"limit": 50, "offset": 50_000}),
]


def level_of(n: int) -> int:
    return 2 if n % 20 == 0 else 1 if n % 10 == 1 else 0  # 5 % private, 10 % restricted


def populate(database_url: str, rows: int) -> None:
    upgrade(database_url)
    engine = create_engine(database_url)
    start = datetime(2026, 1, 1, tzinfo=UTC)
    with engine.begin() as conn:
        for first in range(0, rows, 5000):
            batch = range(first, min(first + 5000, rows))
            ids = {n: str(uuid.UUID(int=n + 1)) for n in batch}
            conn.execute(
                insert(Scan),
                [
                    {
                        "id": ids[n], "sha256": f"{n:064x}", "filename": f"scan-{n}.ply",
                        "format": "ply", "size_bytes": 1000 + n, "status": "ready",
                        "created_at": start + timedelta(seconds=n), "updated_at": start,
                        "access_level": level_of(n), "mesh_report": {"face_count": 100},
                    }
                    for n in batch
                ],
            )  # fmt: skip
            conn.execute(
                insert(HeritageObject),
                [
                    {
                        "id": ids[n], "kind": "moulding", "title": f"Moulding {n}",
                        "accession_id": f"BENCH-{n:06d}", "version": 1,
                        "record": {
                            "kind": "moulding", "title": f"Moulding {n}",
                            "identifiers": [{"value": f"BENCH-{n:06d}"}],
                            "materials": ["plaster"], "patterns": ["egg-and-dart"],
                            "storage_location": f"Store {n % 40}",
                            "field_visibility": {"storage_location": "restricted"},
                            "scans": [{"scan": ids[n]}],
                            **({"visibility": "restricted"} if level_of(n) == 1 else {}),
                            **({"visibility": "private"} if level_of(n) == 2 else {}),
                        },
                        "created_at": start + timedelta(seconds=n), "updated_at": start,
                        "access_level": level_of(n),
                    }
                    for n in batch
                ],
            )  # fmt: skip
            conn.execute(
                insert(ObjectScan), [{"object_id": ids[n], "scan_id": ids[n]} for n in batch]
            )
    if engine.dialect.name == "postgresql":  # as autovacuum leaves a table that settled
        with engine.connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
            conn.execute(text("VACUUM ANALYZE"))
    else:
        with engine.begin() as conn:
            conn.execute(text("ANALYZE"))
    engine.dispose()


@contextmanager
def postgres_database(admin_url: str) -> Iterator[str]:
    from sqlalchemy.engine import make_url

    name = f"heritage_bench_{uuid.uuid4().hex[:8]}"
    admin = create_engine(admin_url, isolation_level="AUTOCOMMIT")
    with admin.connect() as conn:
        conn.execute(text(f'CREATE DATABASE "{name}"'))
    try:
        yield make_url(admin_url).set(database=name).render_as_string(hide_password=False)
    finally:
        with admin.connect() as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


def measure(database_url: str, data_dir: Path, repeat: int) -> dict[str, Any]:
    settings = Settings(
        database_url=database_url,
        data_dir=data_dir,
        sparql_url="http://127.0.0.1:9",  # nothing listens: reads never touch the store
        embedded_worker=False,
    )
    off = mock.patch("service.deps.set_viewer", lambda session, viewer: None)
    timings: dict[str, dict[str, list[float]]] = {}
    with TestClient(create_app(settings, sweep_jobs=False)) as client:
        for path, params in PAGES:
            name = f"{path}?{'&'.join(f'{k}={v}' for k, v in params.items())}"
            samples: dict[str, list[float]] = {"on": [], "off": []}
            for _ in range(3):  # warm both paths (caches, the first compile of each query)
                client.get(path, params=params)
                with off:
                    client.get(path, params=params)
            for _ in range(repeat):
                for mode in ("on", "off"):
                    patch = off if mode == "off" else _nothing()
                    with patch:
                        began = time.perf_counter()
                        response = client.get(path, params=params)
                        samples[mode].append(time.perf_counter() - began)
                    assert response.status_code == 200, response.text
                    body = response.json()
                    if mode == "on":
                        assert all(
                            "storage_location" not in i.get("record", {})
                            or i["record"]["storage_location"] is None
                            for i in body["items"]
                        )
            timings[name] = samples
    report = {}
    for name, samples in timings.items():
        on, off_ = statistics.median(samples["on"]), statistics.median(samples["off"])
        report[name] = {
            "on_ms": round(on * 1000, 2),
            "off_ms": round(off_ * 1000, 2),
            "cost": round(on / off_ - 1, 3),
        }
    return report


@contextmanager
def _nothing() -> Iterator[None]:
    yield


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rows", type=int, default=100_000)
    parser.add_argument("--repeat", type=int, default=40)
    parser.add_argument("--backends", default="sqlite,postgresql")
    parser.add_argument(
        "--postgres",
        default=os.environ.get(
            "HERITAGE_TEST_DATABASE_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/postgres"
        ),
    )
    parser.add_argument("--out", type=Path, default=REPO_ROOT / "docs/bench/visibility_100k.json")
    args = parser.parse_args()
    results: dict[str, Any] = {"rows": args.rows, "repeat": args.repeat, "backends": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for backend in args.backends.split(","):
            data_dir = Path(tmp) / backend
            data_dir.mkdir()
            if backend == "sqlite":
                url = f"sqlite:///{data_dir / 'heritage.db'}"
                began = time.perf_counter()
                populate(url, args.rows)
                print(f"sqlite: {args.rows} rows in {time.perf_counter() - began:.0f} s")
                results["backends"]["sqlite"] = measure(url, data_dir, args.repeat)
            else:
                with postgres_database(args.postgres) as url:
                    began = time.perf_counter()
                    populate(url, args.rows)
                    print(f"postgresql: {args.rows} rows in {time.perf_counter() - began:.0f} s")
                    results["backends"]["postgresql"] = measure(url, data_dir, args.repeat)
            print(json.dumps(results["backends"][backend], indent=2))
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    worst = max(p["cost"] for b in results["backends"].values() for p in b.values())
    print(f"worst cost {worst:+.1%} (target <= +10 %)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
