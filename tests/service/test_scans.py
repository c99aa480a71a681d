"""Scans over the API, ingested by a real worker process on each backend."""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from tests.support import meshes
from tests.support.real_data import DEMOSTHENES, LAURANA, REAL_RIGHTS
from tests.support.serve import wait_for

Auth = Callable[[str], dict[str, str]]


def upload(client: TestClient, auth: Auth, path: Path, name: str | None = None, **fields: str):
    with open(path, "rb") as f:
        return client.post(
            "/scans",
            headers=auth("curator"),
            data=fields,
            files={"file": (name or path.name, f, "application/octet-stream")},
        )


def wait_ingested(client: TestClient, scan_id: str) -> dict:  # type: ignore[type-arg]
    def settled() -> dict | None:  # type: ignore[type-arg]
        scan = client.get(f"/scans/{scan_id}").json()
        return scan if scan["status"] != "pending" else None

    return wait_for(settled, timeout=60, what=f"ingest of {scan_id}")  # type: ignore[return-value]


def _box_files(tmp_path: Path) -> dict[str, Path]:
    vertices, faces = meshes.box_mesh()
    colors = meshes.vertex_colors_for(vertices)
    return {
        "ply-binary": meshes.write_ply(tmp_path / "box.ply", vertices, faces, colors),
        "ply-ascii": meshes.write_ply(
            tmp_path / "box-ascii.ply", vertices, faces, colors, binary=False
        ),
        "obj": meshes.write_obj(tmp_path / "box.obj", vertices, faces),
        "stl-binary": meshes.write_stl(tmp_path / "box.stl", vertices, faces),
        "stl-ascii": meshes.write_stl(tmp_path / "box-ascii.stl", vertices, faces, binary=False),
        "off": meshes.write_off(tmp_path / "box.off", vertices, faces),
        "glb": meshes.write_glb(tmp_path / "box.glb", [(vertices, faces)]),
    }


@pytest.mark.parametrize(
    "kind", ["ply-binary", "ply-ascii", "obj", "stl-binary", "stl-ascii", "off", "glb"]
)
def test_every_format_round_trips_to_ready(client, auth, worker, tmp_path, kind) -> None:  # type: ignore[no-untyped-def]
    path = _box_files(tmp_path)[kind]
    vertices, faces = meshes.box_mesh()
    response = upload(client, auth, path)
    assert response.status_code == 201, response.text
    created = response.json()
    assert response.headers["location"] == f"/scans/{created['id']}"
    assert created["status"] == "pending" and "ingest_job" in created["links"]
    scan = wait_ingested(client, created["id"])
    assert scan["status"] == "ready", scan
    assert scan["face_count"] == len(faces)
    # STL keeps three corners per triangle: nothing is merged, so 3 vertices per face
    expected_vertices = 3 * len(faces) if kind.startswith("stl") else len(vertices)
    assert scan["vertex_count"] == expected_vertices
    assert scan["is_watertight"] is (not kind.startswith("stl"))
    assert scan["component_count"] == (len(faces) if kind.startswith("stl") else 1)
    assert scan["has_vertex_colors"] is kind.startswith("ply")
    assert scan["bbox_min"] == pytest.approx(vertices.min(axis=0).tolist())
    assert scan["bbox_max"] == pytest.approx(vertices.max(axis=0).tolist())
    job = client.get(scan["links"]["ingest_job"]).json()
    assert job["status"] == "succeeded" and job["progress"] == 1.0
    report = client.get(job["files"][0]["href"]).json()
    assert report["vertex_count"] == scan["vertex_count"]


def test_real_scans_ingest_with_exact_counts_and_their_licences(client, auth, worker) -> None:  # type: ignore[no-untyped-def]
    for path, counts in ((LAURANA, (25_160, 50_000)), (DEMOSTHENES, (8_394, 16_719))):
        rights = REAL_RIGHTS[path.name]
        uploaded = upload(client, auth, path, units="mm", **rights).json()
        scan = wait_ingested(client, uploaded["id"])
        assert scan["status"] == "ready"
        assert (scan["vertex_count"], scan["face_count"]) == counts
        assert scan["units"] == "mm" and scan["surface_area"] > 0
        assert scan["rights"] == {
            "licence": rights["licence"],
            "holder": rights["rights_holder"],
            "credit_line": rights["credit_line"],
        }
        download = client.get(f"/scans/{scan['id']}/file")
        assert download.headers["link"] == f'<{rights["licence"]}>; rel="license"'
        # in the CRM graph, and in the store's public dataset (written, then read back)
        turtle = client.get(f"/scans/{scan['id']}", headers={"Accept": "text/turtle"}).text
        assert "P104_is_subject_to" in turtle and rights["licence"] in turtle
        stored = client.post(
            "/sparql",
            data={
                "query": "PREFIX crm: <http://www.cidoc-crm.org/cidoc-crm/> "
                "PREFIX rdfs: <http://www.w3.org/2000/01/rdf-schema#> SELECT ?licence ?who "
                f"WHERE {{ <{scan_iri_of(client, scan['id'])}> crm:P104_is_subject_to ?r . "
                "?r a crm:E30_Right ; crm:P2_has_type ?licence . OPTIONAL { "
                f"<{scan_iri_of(client, scan['id'])}> crm:P105_right_held_by/rdfs:label ?who }} }}"
            },
            headers={"Accept": "application/sparql-results+json"},
        ).json()["results"]["bindings"]
        assert [(b["licence"]["value"], b["who"]["value"]) for b in stored] == [
            (rights["licence"], rights["rights_holder"])
        ]


def scan_iri_of(client: TestClient, scan_id: str) -> str:
    return f"{client.app.state.settings.base_iri}scans/{scan_id}"  # type: ignore[attr-defined]


def test_identical_bytes_give_back_the_same_scan(client, auth, blob_files, tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = _box_files(tmp_path)["ply-binary"]
    first = upload(client, auth, path)
    second = upload(client, auth, path, name="renamed.ply")
    assert (first.status_code, second.status_code) == (201, 200)
    assert second.json()["id"] == first.json()["id"]
    sha = first.json()["sha256"]
    assert sha == hashlib.sha256(path.read_bytes()).hexdigest()
    # one stored copy (a worker may meanwhile have added the ingest report), nothing staged
    assert [p.name for p in blob_files() if p.read_bytes() == path.read_bytes()] == [sha]
    # (a worker writing a report stages it for a moment: what the uploads staged must go)
    wait_for(
        lambda: not any("staging" in p.parts for p in blob_files()),
        timeout=10,
        what="no staged file left",
    )
    assert client.get("/scans").json()["total"] == 1
    assert client.get("/jobs", params={"kind": "ingest"}).json()["total"] == 1


def test_file_download_with_range_and_filename(client, auth, tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = _box_files(tmp_path)["ply-binary"]
    content = path.read_bytes()
    scan_id = upload(client, auth, path, name="Cornice, Wörlitz.ply").json()["id"]
    whole = client.get(f"/scans/{scan_id}/file")
    assert whole.status_code == 200 and whole.content == content
    assert "filename*=utf-8''Cornice%2C%20W%C3%B6rlitz.ply" in whole.headers["content-disposition"]
    assert whole.headers["accept-ranges"] == "bytes"
    part = client.get(f"/scans/{scan_id}/file", headers={"Range": "bytes=10-99"})
    assert part.status_code == 206 and part.content == content[10:100]
    assert part.headers["content-range"] == f"bytes 10-99/{len(content)}"
    past = client.get(f"/scans/{scan_id}/file", headers={"Range": f"bytes={len(content) + 5}-"})
    assert past.status_code == 416


def test_a_browser_following_a_scan_iri_is_sent_to_its_page(client, auth, tmp_path) -> None:  # type: ignore[no-untyped-def]
    scan_id = upload(client, auth, _box_files(tmp_path)["ply-binary"]).json()["id"]
    browser = {"Accept": "text/html,application/xhtml+xml,*/*;q=0.8"}
    opened = client.get(f"/scans/{scan_id}", headers=browser, follow_redirects=False)
    assert (opened.status_code, opened.headers["location"]) == (303, f"/view/scans/{scan_id}")
    assert client.get(f"/scans/{scan_id}").json()["id"] == scan_id


def test_listing_filters_and_pages(client, auth, tmp_path) -> None:  # type: ignore[no-untyped-def]
    files = _box_files(tmp_path)
    for kind in ("ply-binary", "ply-ascii", "obj"):
        assert upload(client, auth, files[kind]).status_code == 201
    assert client.get("/scans", params={"format": "ply"}).json()["total"] == 2
    assert client.get("/scans", params={"format": "obj"}).json()["total"] == 1
    by_status = {
        status: client.get("/scans", params={"status": status}).json()
        for status in ("pending", "ready", "rejected", "failed")
    }
    # a worker may be ingesting: a scan seen pending may be ready by the next request
    counted = sum(page["total"] for page in by_status.values())
    assert 3 <= counted <= 3 + by_status["pending"]["total"]
    assert all(
        item["status"] == status for status, page in by_status.items() for item in page["items"]
    )
    page = client.get("/scans", params={"limit": 2, "offset": 2}).json()
    assert (page["total"], len(page["items"])) == (3, 1)
    bad = client.get("/scans", params={"format": "exe"})
    assert bad.status_code == 422 and bad.headers["content-type"] == "application/problem+json"


def test_delete_removes_rows_and_blobs(client, auth, worker, blob_files, tmp_path) -> None:  # type: ignore[no-untyped-def]
    before = blob_files()
    scan_id = upload(client, auth, _box_files(tmp_path)["obj"]).json()["id"]
    scan = wait_ingested(client, scan_id)
    job_id = scan["links"]["ingest_job"].rsplit("/", 1)[1]
    assert len(blob_files()) == len(before) + 2  # the scan and its mesh report
    assert client.delete(f"/scans/{scan_id}", headers=auth("curator")).status_code == 204
    assert client.get(f"/scans/{scan_id}").status_code == 404
    assert client.get(f"/jobs/{job_id}").status_code == 404
    assert blob_files() == before
    assert client.delete(f"/scans/{scan_id}", headers=auth("curator")).status_code == 404


def test_reingest_returns_a_job_location(client, auth, worker, tmp_path) -> None:  # type: ignore[no-untyped-def]
    scan_id = upload(client, auth, _box_files(tmp_path)["off"]).json()["id"]
    wait_ingested(client, scan_id)
    response = client.post(f"/scans/{scan_id}/ingest", headers=auth("curator"))
    assert response.status_code == 202
    job_id = response.json()["id"]
    assert response.headers["location"] == f"/jobs/{job_id}"
    wait_for(
        lambda: client.get(f"/jobs/{job_id}").json()["status"] == "succeeded", what="re-ingest"
    )
    assert client.get(f"/scans/{scan_id}").json()["status"] == "ready"
    assert client.get("/jobs", params={"scan_id": scan_id}).json()["total"] == 2


def test_derived_file_iri_negotiates_its_provenance(client, auth, worker, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from rdflib import Graph, URIRef

    from ontology.namespaces import CRMDIG

    scan = wait_ingested(client, upload(client, auth, _box_files(tmp_path)["obj"]).json()["id"])
    job = client.get(scan["links"]["ingest_job"]).json()
    href = job["files"][0]["href"]
    assert client.get(href).json()["vertex_count"] == scan["vertex_count"]  # the file itself
    turtle = client.get(href, headers={"Accept": "text/turtle"})
    assert turtle.status_code == 200 and turtle.headers["content-type"].startswith("text/turtle")
    graph = Graph().parse(data=turtle.content, format="turtle")
    base = client.app.state.settings.base_iri  # type: ignore[attr-defined]
    derivation = graph.value(
        predicate=CRMDIG["L22_created_derivative"], object=URIRef(f"{base}{href.lstrip('/')}")
    )
    assert (
        derivation,
        CRMDIG["L21_used_as_derivation_source"],
        URIRef(f"{base}scans/{scan['id']}"),
    ) in graph
    assert graph.value(derivation, CRMDIG["L23_used_software_or_firmware"]) is not None
    assert client.get(href, headers={"Accept": "image/png"}).status_code == 406


def test_a_zipped_textured_obj_and_a_textured_glb_ingest_with_colours(
    client, auth, worker, tmp_path
) -> None:  # type: ignore[no-untyped-def]
    for path, fmt, media in (
        (meshes.write_textured_obj_zip(tmp_path / "scan.zip"), "zip", "application/zip"),
        (meshes.write_textured_glb(tmp_path / "scan.glb"), "glb", "model/gltf-binary"),
    ):
        response = upload(client, auth, path)
        assert response.status_code == 201, response.text
        scan = wait_ingested(client, response.json()["id"])
        assert scan["status"] == "ready", scan
        assert scan["format"] == fmt and scan["has_vertex_colors"] is True
        assert any("bake" in note for note in scan["mesh_report"]["notes"]), scan["mesh_report"]
        download = client.get(f"/scans/{scan['id']}/file")
        assert download.headers["content-type"].startswith(media)
        assert download.content == path.read_bytes()
    two = upload(client, auth, meshes.write_textured_obj_zip(tmp_path / "two.zip", extra_obj=True))
    scan = wait_ingested(client, two.json()["id"])
    assert scan["status"] == "rejected" and "exactly one .obj" in scan["reason"]


def test_meshes_without_a_surface_are_rejected_with_the_reason(
    client, auth, worker, tmp_path
) -> None:  # type: ignore[no-untyped-def]
    """Faces that exist but cover nothing: all one point, all on one line, all zero-area
    triangles (an STL of construction lines). Each is `rejected`, never `ready`."""
    cases = {
        "point.off": ("OFF\n3 1 0\n1 1 1\n1 1 1\n1 1 1\n3 0 1 2\n", "one point"),
        "line.off": ("OFF\n4 2 0\n0 0 0\n1 1 1\n2 2 2\n3 3 3\n3 0 1 2\n3 1 2 3\n", "one line"),
        "slivers.off": (
            "OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 1\n3 2 3 3\n",
            "zero area",
        ),
    }
    for name, (text, reason) in cases.items():
        path = tmp_path / name
        path.write_text(text)
        scan = wait_ingested(client, upload(client, auth, path).json()["id"])
        assert scan["status"] == "rejected", (name, scan)
        assert reason in scan["reason"], (name, scan["reason"])
    ok = tmp_path / "triangle.off"
    ok.write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    assert wait_ingested(client, upload(client, auth, ok).json()["id"])["status"] == "ready"
