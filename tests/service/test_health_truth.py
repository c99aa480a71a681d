"""Health that tells the truth, part by part, and storage failures as 503 problems that name
no path (the blob store's directory really broken on disk, not a mock)."""

from __future__ import annotations

import io
from collections.abc import Callable, Iterator
from datetime import timedelta
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import update

from service.db import utcnow
from service.graphs.models import GraphOutbox
from tests.service.test_bad_input import assert_problem
from tests.service.test_objects import buck_record
from tests.service.test_visibility import ply_bytes

Auth = Callable[[str], dict[str, str]]


def test_every_part_is_checked_and_named(client: TestClient) -> None:
    health = client.get("/health")
    assert health.status_code == 200, health.text
    checks = health.json()["checks"]
    assert set(checks) >= {"database", "blob_store", "broker", "triple_store", "graph_outbox"}
    assert set(checks.values()) == {"ok"} and health.json()["status"] == "ok"


@pytest.fixture
def broken_blobs(client: TestClient) -> Iterator[Path]:
    """The staging directory replaced by a file: every write there fails as on a lost mount
    (ENOTDIR; a read-only directory would not stop root, whom CI runs as)."""
    staging = client.app.state.blobs.staging_dir  # type: ignore[attr-defined]
    aside = staging.with_name(staging.name + "-aside")
    staging.rename(aside)
    staging.write_bytes(b"not a directory")
    try:
        yield staging
    finally:
        staging.unlink()
        aside.rename(staging)


def test_a_blob_store_that_cannot_be_written_is_a_503_without_paths(
    client: TestClient, auth: Auth, broken_blobs: Path
) -> None:
    health = client.get("/health")
    assert health.status_code == 503
    assert health.json()["checks"]["blob_store"].startswith("not writable")
    assert str(broken_blobs) not in health.text
    refused = client.post(
        "/scans",
        headers=auth("curator"),
        files={"file": ("box.ply", io.BytesIO(ply_bytes(4.0)), "model/ply")},
    )
    assert_problem(refused, 503, "cannot be written")
    assert str(broken_blobs) not in refused.text and "/" not in refused.json()["detail"]
    assert client.get("/scans", headers=auth("curator")).json()["total"] == 0


def test_a_stuck_outbox_degrades_health(client: TestClient, auth: Auth, session_factory) -> None:  # type: ignore[no-untyped-def]
    store = client.app.state.graph_sync  # type: ignore[attr-defined]
    assert client.post("/objects", headers=auth("curator"), json=buck_record()).status_code == 201
    with session_factory() as session:  # a change that has waited an hour (none waits now)
        session.add(GraphOutbox(subject_kind="object", subject_id="gone"))
        session.commit()
        session.execute(update(GraphOutbox).values(created_at=utcnow() - timedelta(hours=1)))
        session.commit()
    health = client.get("/health").json()
    assert health["status"] == "degraded" and health["checks"]["graph_outbox"].startswith("stuck")
    store.replay()  # the entry's subject is gone: its graph is deleted, the entry cleared
    assert client.get("/health").json()["checks"]["graph_outbox"] == "ok"
