"""The access matrix: every read route x {anonymous, each role} x {public, restricted,
private, embargoed, past embargo}, on a collection a real worker analysed. A viewer who may
not see a row gets a 404 that names nothing, and no list, count, file or ranking shows it;
a viewer who may gets it. docs/access.md lists the same matrix."""

from __future__ import annotations

import io
import re
from collections.abc import Callable
from typing import Any

import pytest
from fastapi.testclient import TestClient

from tests.service.test_access import PUBLIC_READS
from tests.service.test_analysis import _wait_job
from tests.service.test_objects import buck_record
from tests.service.test_visibility import SEEN_BY, SETTINGS, VIEWERS, headers, ply_bytes
from tests.support.serve import REPO_ROOT, wait_for

Auth = Callable[[str], dict[str, str]]
# Read routes that show no collection row (or only through /sparql: its own suite).
NOT_ROW_ROUTES = {"/health", "/metrics", "/vocabulary", "/context.jsonld", "/sparql"}
# Reads of one row, by the row they show (the rest are lists).
ROW_ROUTES = {path for _, path in PUBLIC_READS if "{" in path and path not in NOT_ROW_ROUTES}
LIST_ROUTES = {"/scans", "/objects", "/jobs", "/assignments"}
# Rows of a kind only their requester and the curators see: the matrix's sixth column.
OWNED_ROUTES = {"/searches/{search_id}", "/fabrication-jobs/{job_id}"}


@pytest.fixture
def matrix(client: TestClient, auth: Auth, worker) -> dict[str, dict[str, Any]]:  # type: ignore[no-untyped-def]
    curator = auth("curator")
    rows: dict[str, dict[str, Any]] = {}
    for n, (name, setting) in enumerate(SETTINGS.items()):
        scan = client.post(
            "/scans",
            headers=curator,
            files={"file": (f"{name}.ply", io.BytesIO(ply_bytes(20.0 + n)), "model/ply")},
        ).json()
        record = buck_record(f"MTX-{n}") | setting | {"scans": [{"scan": scan["id"]}]}
        obj = client.post("/objects", headers=curator, json=record)
        assert obj.status_code == 201, obj.text
        rows[name] = {"scan": scan["id"], "object": obj.json()["id"]}
    for row in rows.values():
        assert wait_ingested(client, row["scan"], curator)["status"] == "ready"
        job = client.post(f"/scans/{row['scan']}/analyses", headers=curator)
        assert job.status_code == 202, job.text
        row["job"] = job.json()["id"]
    for name, row in rows.items():
        assert _wait_job(client, row["job"], headers=curator)["status"] == "succeeded", name
        guess = client.post(
            "/assignments",
            headers=curator,
            json={
                "scan_id": row["scan"],
                "facet": "patterns",
                "term": "fret",
                "confidence": 0.5,
                "method": "test",
                "neighbours": [r["scan"] for r in rows.values()],
            },
        )
        assert guess.status_code == 201, guess.text
        row["assignment"] = guess.json()["id"]
    return rows


def wait_ingested(client: TestClient, scan_id: str, key: dict[str, str]) -> dict[str, Any]:
    def settled() -> dict[str, Any] | None:
        scan: dict[str, Any] = client.get(f"/scans/{scan_id}", headers=key).json()
        return None if scan["status"] == "pending" else scan

    return wait_for(settled, timeout=120, interval=0.2, what=f"ingest of {scan_id}")  # type: ignore[return-value]


def _url(path: str, row: dict[str, Any]) -> str:
    return (
        path.replace("{scan_id}", row["scan"])
        .replace("{object_id}", row["object"])
        .replace("{job_id}", row["job"])
        .replace("{name}", "best-view.png")
    )


def _ids_in(text: str, rows: dict[str, dict[str, Any]]) -> set[str]:
    return {
        name
        for name, row in rows.items()
        if any(row[part] in text for part in ("scan", "object", "job", "assignment"))
    }


def test_every_read_route_shows_each_viewer_only_what_they_may_see(
    client: TestClient, auth: Auth, matrix: dict[str, dict[str, Any]]
) -> None:
    row_routes = sorted(ROW_ROUTES - OWNED_ROUTES)
    assert len(row_routes) >= 13
    for viewer in VIEWERS:
        key = headers(auth, viewer)
        allowed = {name for name, seen in SEEN_BY.items() if viewer in seen}
        for path in row_routes:
            for name, row in matrix.items():
                response = client.get(_url(path, row), headers=key)
                if name in allowed:
                    assert response.status_code != 404, (viewer, path, name, response.text)
                    assert response.status_code < 500, (viewer, path, name)
                    if response.headers["content-type"].startswith(("application/json", "text")):
                        leaked = _ids_in(response.text, matrix) - allowed
                        assert not leaked, (viewer, path, name, leaked)  # e.g. in /similar
                else:
                    assert response.status_code == 404, (viewer, path, name)
                    # the problem may echo the URL it was asked; nothing else of the row
                    told = response.text
                    for part in row.values():
                        told = told.replace(part, "") if part in _url(path, row) else told
                    assert not _ids_in(told, matrix), (viewer, path, name)
        for path in sorted(LIST_ROUTES):
            listed = client.get(path, headers=key, params={"limit": 200})
            assert listed.status_code == 200, (viewer, path)
            assert _ids_in(listed.text, matrix) == allowed, (viewer, path)
        page = client.get("/scans", headers=key).json()
        assert page["total"] == len(allowed), viewer  # counts give nothing away


def test_a_ranking_closes_over_what_is_hidden(
    client: TestClient, auth: Auth, matrix: dict[str, dict[str, Any]]
) -> None:
    query = matrix["public"]["scan"]
    for viewer in VIEWERS:
        allowed = {name for name, seen in SEEN_BY.items() if viewer in seen}
        ranked = client.get(
            f"/scans/{query}/similar",
            headers=headers(auth, viewer),
            params={"k": 10, "method": "d2"},
        ).json()
        names = [
            n for item in ranked["items"] for n, r in matrix.items() if r["scan"] == item["scan_id"]
        ]
        assert set(names) == allowed - {"public"}, viewer  # every visible one, no gap
        distances = [item["distance"] for item in ranked["items"]]
        assert distances == sorted(distances), viewer


def test_a_requested_job_is_its_requesters_and_the_curators(
    client: TestClient, auth: Auth, matrix: dict[str, dict[str, Any]]
) -> None:
    scan = matrix["public"]["scan"]
    asked = client.post(f"/scans/{scan}/segmentations", headers=auth("researcher"), json={})
    assert asked.status_code == 202, asked.text
    job_id = asked.json()["id"]
    for viewer in VIEWERS:
        status = client.get(f"/jobs/{job_id}", headers=headers(auth, viewer)).status_code
        listed = client.get(
            "/jobs", headers=headers(auth, viewer), params={"kind": "segmentation"}
        ).json()["total"]
        sees = viewer in ("researcher", "curator", "admin")
        assert (status, listed) == ((200, 1) if sees else (404, 0)), viewer
    # another researcher's key does not see it
    other = client.post("/keys", headers=auth("admin"), json={"role": "researcher"}).json()
    bearer = {"Authorization": f"Bearer {other['secret']}"}
    assert client.get(f"/jobs/{job_id}", headers=bearer).status_code == 404


def test_docs_list_every_read_route_with_its_rule() -> None:
    text = (REPO_ROOT / "docs" / "access.md").read_text()
    table = set(re.findall(r"^\| `(?:GET|POST) ([^`]+)` \|", text, re.MULTILINE))
    reads = {path for _, path in PUBLIC_READS}
    assert reads <= table, sorted(reads - table)


def test_one_result_file_can_be_closed_and_comes_under_its_scans_licence(
    client: TestClient, auth: Auth, matrix: dict[str, dict[str, Any]]
) -> None:
    row = matrix["public"]
    file_url = f"/jobs/{row['job']}/files/best-view.png"
    picture_url = f"/scans/{row['scan']}/views/best.png"
    assert client.get(file_url).headers["cache-control"].startswith("public")
    closed = client.patch(file_url, headers=auth("curator"), json={"visibility": "private"})
    assert closed.status_code == 200, closed.text
    (best,) = [f for f in closed.json()["files"] if f["name"] == "best-view.png"]
    assert (best["visibility"], best["access"]) == ("private", "private")
    for viewer, want in (("anonymous", 404), ("researcher", 404), ("curator", 200)):
        key = headers(auth, viewer)
        assert client.get(file_url, headers=key).status_code == want, viewer
        assert client.get(picture_url, headers=key).status_code == want, viewer
    assert (
        client.get(file_url, headers=auth("curator")).headers["cache-control"].startswith("private")
    )
    # the rest of the job stays as its scan
    assert client.get(f"/jobs/{row['job']}/files/thumbnail.png").status_code == 200
    assert client.patch(file_url, headers=auth("curator"), json={}).status_code == 422
    client.patch(file_url, headers=auth("curator"), json={"visibility": "inherit"})
    assert client.get(file_url).status_code == 200
    # a derived file comes under its scan's licence
    licence = "https://creativecommons.org/licenses/by-nc/4.0/"
    patched = client.patch(
        f"/scans/{row['scan']}", headers=auth("curator"), json={"rights": {"licence": licence}}
    )
    assert patched.status_code == 200, patched.text
    for url in (file_url, picture_url, f"/scans/{row['scan']}/file"):
        assert client.get(url).headers["link"] == f'<{licence}>; rel="license"', url
