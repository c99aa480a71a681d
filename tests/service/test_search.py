"""Search by a mesh that is not in the collection, and SIFT-flow re-ranking fanned out over
a real Celery worker (a group whose answers come back through the result backend)."""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from service.app import create_app
from service.blobs import BlobStore
from service.settings import Settings
from service.similarity.rerank import CeleryReranker, LocalReranker
from synthetic import MouldingSpec, generate_moulding
from tests.conftest import wait_for
from tests.service.test_analysis import _wait_job
from tests.service.test_similarity import _analysed_scan, _object

Auth = Callable[[str], dict[str, str]]


@pytest.fixture
def meshes(tmp_path: Path) -> dict[str, Path]:
    specs = {
        "egg": MouldingSpec(pattern="egg-and-dart", period_mm=50, target_vertices=3_000, seed=11),
        "bead": MouldingSpec(pattern="bead-and-reel", period_mm=40, target_vertices=3_000, seed=12),
        "fret": MouldingSpec(pattern="fret", period_mm=50, target_vertices=3_000, seed=13),
        "query": MouldingSpec(pattern="egg-and-dart", period_mm=46, target_vertices=3_000, seed=14),
    }
    return {name: generate_moulding(s).save(tmp_path, name)["mesh"] for name, s in specs.items()}


def _client_with(settings: Settings, **changes: object) -> Iterator[TestClient]:
    with TestClient(create_app(settings.model_copy(update=changes), sweep_jobs=False)) as client:
        yield client


@pytest.fixture
def fanout_client(settings: Settings, client: TestClient) -> Iterator[TestClient]:
    # no ranking cache: these clients are compared with each other on the same queries
    yield from _client_with(
        settings, siftflow_fanout=True, siftflow_fanout_chunk=1, similarity_cache_entries=0
    )


@pytest.fixture
def api_client(settings: Settings, client: TestClient) -> Iterator[TestClient]:
    """Aligns in the API process, whatever the backend's default."""
    yield from _client_with(settings, siftflow_fanout=False, similarity_cache_entries=0)


def _search(client: TestClient, auth: Auth, path: Path, role: str = "researcher", **fields: str):  # type: ignore[no-untyped-def]
    with open(path, "rb") as f:
        return client.post(
            "/search",
            headers=auth(role),
            data=fields,
            files={"file": (path.name, f, "application/octet-stream")},
        )


def _results(client: TestClient, search_id: str, headers: dict[str, str], **params: object) -> dict:  # type: ignore[type-arg]
    """``headers``: a key that may see the search (its researcher's, or a curator's)."""

    def ready() -> dict | None:  # type: ignore[type-arg]
        response = client.get(f"/searches/{search_id}", params=params, headers=headers)
        if response.status_code == 202:
            return None
        assert response.status_code == 200, response.text
        return response.json()  # type: ignore[no-any-return]

    return wait_for(ready, timeout=180, interval=0.25, what=f"search {search_id}")  # type: ignore[return-value]


def test_search_by_mesh_ranks_the_collection_and_keeps_nothing(
    client: TestClient, fanout_client: TestClient, api_client: TestClient, auth: Auth, worker,
    settings: Settings, meshes: dict[str, Path],
) -> None:  # type: ignore[no-untyped-def]  # fmt: skip
    scans = {name: _analysed_scan(client, auth, meshes[name]) for name in ("egg", "bead", "fret")}
    _object(client, auth, "ACC-egg", scans["egg"], patterns=["egg-and-dart"])
    total_before = client.get("/scans").json()["total"]

    posted = _search(client, auth, meshes["query"])
    assert posted.status_code == 202, posted.text
    search = posted.json()
    assert search["stored"] is False and posted.headers["location"] == f"/searches/{search['id']}"

    # descriptor ranking in the API process
    by_d2 = _results(client, search["id"], auth("curator"), method="d2", k=2)
    assert by_d2["search_id"] == search["id"] and by_d2["method"] == "d2"
    assert len(by_d2["items"]) == 2 and by_d2["rerank"] is None
    assert {i["scan_id"] for i in by_d2["items"]} <= set(scans.values())
    # SIFT flow, fanned out: one task per candidate (chunk 1), answered by the worker
    key = auth("researcher")  # re-ranking needs a key
    aligned = fanout_client.get(
        f"/searches/{search['id']}", params={"method": "siftflow"}, headers=key
    ).json()
    assert aligned["rerank"]["where"] == "workers" and aligned["rerank"]["tasks"] == 3
    assert [i["rank"] for i in aligned["items"]] == [1, 2, 3]
    # the workers computed what the API would have: same distances, same order
    local = api_client.get(
        f"/searches/{search['id']}", params={"method": "siftflow"}, headers=key
    ).json()
    assert local["rerank"]["where"] == "api" and local["rerank"]["tasks"] == 0
    assert [i["scan_id"] for i in local["items"]] == [i["scan_id"] for i in aligned["items"]]
    np.testing.assert_allclose(
        [i["distance"] for i in aligned["items"]], [i["distance"] for i in local["items"]]
    )
    egg = next(i for i in aligned["items"] if i["scan_id"] == scans["egg"])
    assert egg["links"]["object"].startswith("/objects/")
    # the query's own best view is served; the mesh itself is gone, and no scan was added
    view = client.get(aligned["links"]["query_best_view"], headers=auth("curator"))
    assert view.status_code == 200 and view.content[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list((settings.blob_root / "queries").glob("*"))
    assert client.get("/scans").json()["total"] == total_before


def test_similar_scans_fanned_out_match_the_api_and_survive_a_silent_queue(
    client: TestClient, fanout_client: TestClient, api_client: TestClient, auth: Auth, worker,
    settings: Settings, meshes: dict[str, Path],
) -> None:  # type: ignore[no-untyped-def]  # fmt: skip
    scans = {name: _analysed_scan(client, auth, meshes[name]) for name in ("egg", "bead", "fret")}
    key = auth("researcher")  # re-ranking needs a key
    fanned = fanout_client.get(
        f"/scans/{scans['egg']}/similar", params={"method": "siftflow"}, headers=key
    ).json()
    assert (fanned["rerank"]["where"], fanned["rerank"]["tasks"]) == ("workers", 2)
    assert fanned["rerank"]["candidates"] == 2
    # the same alignments computed in the API, from the same stored best views
    own = api_client.get(
        f"/scans/{scans['egg']}/similar", params={"method": "siftflow"}, headers=key
    ).json()
    assert own["rerank"]["where"] == "api"
    assert [i["scan_id"] for i in own["items"]] == [i["scan_id"] for i in fanned["items"]]
    np.testing.assert_allclose(
        [i["distance"] for i in own["items"]], [i["distance"] for i in fanned["items"]]
    )
    # workers that do not answer in time (here: nobody consumes the queue): the API aligns
    # the candidates itself, and the query is slower but answered
    views = [
        hashlib.sha256(client.get(f"/scans/{scans[n]}/views/best.png").content).hexdigest()
        for n in ("egg", "bead", "fret")
    ]
    celery, blobs = fanout_client.app.state.celery, BlobStore(settings.blob_root)  # type: ignore[attr-defined]
    unattended = "similarity-unattended"
    try:
        late = CeleryReranker(celery, blobs, chunk=1, timeout=0.5, queue=unattended)(
            views[0], views[1:]
        )
    finally:
        with celery.connection_for_write() as connection:
            connection.default_channel.queue_purge(unattended)
    assert (late.where, late.tasks) == ("api", 0) and late.seconds >= 0.5
    here = LocalReranker(blobs)(views[0], views[1:])
    np.testing.assert_allclose(late.distances, here.distances)


def test_search_with_store_adds_an_analysed_scan(
    client: TestClient, auth: Auth, worker, meshes: dict[str, Path]
) -> None:  # type: ignore[no-untyped-def]
    assert _search(client, auth, meshes["fret"], store="true").status_code == 403  # researcher
    stored = _search(client, auth, meshes["fret"], role="curator", store="true")
    assert stored.status_code == 202, stored.text
    body = stored.json()
    assert body["stored"] is True and body["links"]["results"].endswith("/similar")

    def analysed() -> dict | None:  # type: ignore[type-arg]
        jobs = client.get("/jobs", params={"scan_id": body["scan_id"], "kind": "analysis"})
        items = jobs.json()["items"]
        return items[0] if items else None

    job = wait_for(analysed, timeout=120, interval=0.25, what="the analysis after ingest")
    assert _wait_job(client, job["id"], headers=auth("curator"))["status"] == "succeeded"  # type: ignore[index]
    assert client.get(body["links"]["results"]).status_code == 200


def test_bad_searches_are_refused_and_leave_nothing(
    client: TestClient, auth: Auth, worker, settings: Settings, tmp_path: Path
) -> None:  # type: ignore[no-untyped-def]
    text = tmp_path / "notes.txt"
    text.write_text("not a mesh")
    assert _search(client, auth, text).status_code == 415
    empty = tmp_path / "empty.ply"
    empty.write_bytes(b"")
    assert _search(client, auth, empty).status_code == 422
    flag = _search(client, auth, text, store="perhaps")
    assert flag.status_code == 422 and "store must be true or false" in flag.json()["detail"]
    assert client.post("/search").status_code == 401
    assert client.get("/searches/nope").status_code == 404
    # passes the quick checks, fails in the worker: the search answers 422, the file is gone
    broken = tmp_path / "broken.off"
    broken.write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n")
    posted = _search(client, auth, broken)
    assert posted.status_code == 202, posted.text
    _wait_job(client, posted.json()["id"], headers=auth("curator"))
    failed = client.get(f"/searches/{posted.json()['id']}", headers=auth("curator"))
    assert failed.status_code == 422 and "usable mesh" in failed.json()["detail"]
    assert not list((settings.blob_root / "queries").glob("*"))
    assert not list((settings.blob_root / "staging").glob("*"))
    assert client.get("/scans").json()["total"] == 0
