"""The analysis of a scan over the API: a real worker computes saliency, the best view,
pictures and descriptors; they are served, and recorded as CRMdig derivations."""

from __future__ import annotations

import io
from collections.abc import Callable
from pathlib import Path

import httpx
import numpy as np
import pytest
from fastapi.testclient import TestClient
from PIL import Image
from rdflib import Graph

from ontology.namespaces import CRMDIG
from synthetic import MouldingSpec, generate_moulding
from tests.service.test_scans import upload, wait_ingested
from tests.support import meshes
from tests.support.serve import Serve, wait_for
from workers.geometry.mesh_io import load_mesh
from workers.geometry.web_copy import glb_json

Auth = Callable[[str], dict[str, str]]
PICTURES = (
    "views/best.png",
    "saliency.png",
    "thumbnail.png",
    "preview.png",
    "saliency.ply",
    "web.glb",
)


@pytest.fixture(scope="module")
def moulding_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    generated = generate_moulding(
        MouldingSpec(pattern="egg-and-dart", repeats=3, target_vertices=6_000, seed=3)
    )
    return generated.save(tmp_path_factory.mktemp("analysis"), "egg")["mesh"]


def _wait_job(
    client: TestClient,
    job_id: str,
    timeout: float = 180,
    headers: dict[str, str] | None = None,
) -> dict:  # type: ignore[type-arg]
    """``headers``: a key that may see the job (one asked for is its requester's and the
    curators')."""

    def finished() -> dict | None:  # type: ignore[type-arg]
        job = client.get(f"/jobs/{job_id}", headers=headers).json()
        return job if job["status"] in ("succeeded", "failed") else None

    return wait_for(finished, timeout=timeout, interval=0.25, what=f"job {job_id}")  # type: ignore[return-value]


def test_analysis_computes_and_serves_every_picture(
    client: TestClient, auth: Auth, worker, moulding_file: Path
) -> None:  # type: ignore[no-untyped-def]
    scan = upload(client, auth, moulding_file).json()
    assert wait_ingested(client, scan["id"])["status"] == "ready"
    scan_id = scan["id"]

    missing = client.get(f"/scans/{scan_id}/views/best.png")
    assert missing.status_code == 404
    assert "POST /scans/" in missing.json()["detail"]  # says how to get one
    assert client.get(f"/scans/{scan_id}/analysis").json()["status"] == "none"

    response = client.post(f"/scans/{scan_id}/analyses", headers=auth("researcher"))
    assert response.status_code == 202, response.text
    assert response.headers["Location"] == f"/jobs/{response.json()['id']}"
    job = _wait_job(client, response.json()["id"])
    assert job["status"] == "succeeded", job
    assert job["progress"] == 1.0
    names = {f["name"] for f in job["files"]}
    assert {
        "best-view.png",
        "saliency.png",
        "thumbnail.png",
        "preview.png",
        "saliency.ply",
        "web.glb",
        "analysis.json",
    } <= names

    best = Image.open(io.BytesIO(client.get(f"/scans/{scan_id}/views/best.png").content))
    assert best.mode == "L" and best.size == (256, 256)
    pixels = np.asarray(best)
    assert pixels.std() > 5  # an object, not a blank frame
    coloured = Image.open(io.BytesIO(client.get(f"/scans/{scan_id}/saliency.png").content))
    assert coloured.mode == "RGB" and coloured.size[1] >= 256
    thumb = Image.open(io.BytesIO(client.get(f"/scans/{scan_id}/thumbnail.png").content))
    assert thumb.mode == "RGB" and max(thumb.size) == 256
    preview = Image.open(io.BytesIO(client.get(f"/scans/{scan_id}/preview.png").content))
    assert preview.mode == "RGB" and preview.size == (512, 512)
    # plaster on white: the object is warm grey, not the grayscale descriptor
    rgb = np.asarray(preview, dtype=float)
    on_object = (rgb < 250).any(axis=2)
    assert on_object.mean() > 0.05
    assert (rgb[on_object][:, 0] >= rgb[on_object][:, 2]).mean() > 0.9
    for picture in PICTURES:
        response = client.get(f"/scans/{scan_id}/{picture}")
        assert response.status_code == 200, picture
        assert response.headers["etag"]

    mesh_path = Path(moulding_file).with_name("saliency-download.ply")
    mesh_path.write_bytes(client.get(f"/scans/{scan_id}/saliency.ply").content)
    mesh = load_mesh(mesh_path, "ply")
    assert len(mesh.vertices) == wait_ingested(client, scan_id)["vertex_count"]
    assert mesh.vertex_colors is not None

    analysis = client.get(f"/scans/{scan_id}/analysis").json()
    assert analysis["status"] == "ready" and analysis["job"]["id"] == job["id"]
    summary = analysis["summary"]
    assert summary["best_view"]["viewpoints"] == 300
    assert 0 <= summary["best_view"]["index"] < 300
    assert len(summary["descriptors"]["d2"]) > 8
    assert sum(summary["descriptors"]["d2"]) == pytest.approx(1.0)
    assert sum(summary["descriptors"]["saliency_histogram"]) == pytest.approx(1.0)
    assert set(summary["timings"]) >= {"saliency_s", "best_view_s"}
    assert analysis["links"]["best_view"] == f"/scans/{scan_id}/views/best.png"
    assert analysis["links"]["web_copy"] == f"/scans/{scan_id}/web.glb"
    assert summary["web_copy"]["faces"] == summary["simplified"]["faces"]
    assert "web_copy_s" in summary["timings"]
    web = client.get(f"/scans/{scan_id}/web.glb")
    assert web.headers["content-type"] == "model/gltf-binary"
    assert web.content[:4] == b"glTF" and len(web.content) == summary["web_copy"]["bytes"]
    assert glb_json(web.content)["scenes"][0]["extras"]["units"] == "mm"

    # each picture is a D9 Data Object derived from the scan by a D3 Formal Derivation
    turtle = client.get(f"/scans/{scan_id}", headers={"Accept": "text/turtle"}).text
    graph = Graph().parse(data=turtle, format="turtle")
    created = {str(o) for o in graph.objects(None, CRMDIG["L22_created_derivative"])}
    for name in ("best-view.png", "saliency.png", "saliency.ply"):
        assert any(iri.endswith(f"/jobs/{job['id']}/files/{name}") for iri in created), name
    sources = set(graph.objects(None, CRMDIG["L21_used_as_derivation_source"]))
    assert any(str(source).endswith(f"/scans/{scan_id}") for source in sources)


def test_analysis_refuses_what_it_cannot_analyse(
    client: TestClient, auth: Auth, worker, tmp_path: Path
) -> None:  # type: ignore[no-untyped-def]
    assert client.post("/scans/nope/analyses", headers=auth("researcher")).status_code == 404
    broken = meshes.write_ply_with_face_index_past_end(tmp_path / "broken.ply")
    response = upload(client, auth, broken)
    scan_id = response.json()["id"]
    assert wait_ingested(client, scan_id)["status"] == "rejected"
    refused = client.post(f"/scans/{scan_id}/analyses", headers=auth("curator"))
    assert refused.status_code == 409
    assert "ingest" in refused.json()["detail"]
    assert client.post(f"/scans/{scan_id}/analyses").status_code == 401
    assert client.post(f"/scans/{scan_id}/analyses", headers=auth("fabricator")).status_code == 403
    bad = client.post(f"/scans/{scan_id}/analyses", headers=auth("curator"), json={"viewpoints": 2})
    assert bad.status_code == 422
    unknown = client.post(
        f"/scans/{scan_id}/analyses", headers=auth("curator"), json={"colour": "red"}
    )
    assert unknown.status_code == 422


@pytest.mark.slow
def test_every_upload_is_analysed_by_the_embedded_worker(
    tmp_path: Path, moulding_file: Path
) -> None:
    serve = Serve(tmp_path / "data", tmp_path / "serve.log")
    try:
        curator = serve.key("curator")
        response = httpx.post(
            f"{serve.url}/scans",
            headers=curator,
            timeout=30,
            files={"file": ("egg.ply", moulding_file.read_bytes())},
            data={"units": "mm"},
        )
        assert response.status_code == 201, response.text
        scan_id = response.json()["id"]

        def analysed() -> dict | None:  # type: ignore[type-arg]
            body = httpx.get(f"{serve.url}/scans/{scan_id}/analysis", timeout=10).json()
            return body if body["status"] in ("ready", "failed") else None

        body = wait_for(analysed, timeout=240, interval=0.5, what="the analysis after ingest")
        assert body["status"] == "ready", body  # type: ignore[index]
        png = httpx.get(f"{serve.url}/scans/{scan_id}/views/best.png", timeout=10)
        assert png.status_code == 200 and png.headers["content-type"] == "image/png"
    finally:
        serve.stop()


def test_the_up_axis_is_set_on_upload_and_by_patch_and_redraws_the_pictures(
    client: TestClient, auth: Auth, worker, moulding_file: Path
) -> None:  # type: ignore[no-untyped-def]
    refused = upload(client, auth, moulding_file, up_axis="sideways")
    assert refused.status_code == 422, refused.text
    assert refused.headers["content-type"] == "application/problem+json"
    assert "up_axis must be one of" in refused.json()["detail"]

    scan = upload(client, auth, moulding_file, up_axis="-y").json()
    assert scan["up_axis"] == "-y"
    scan_id = scan["id"]
    assert wait_ingested(client, scan_id)["status"] == "ready"

    # not analysed yet: the patch only records it
    patched = client.patch(f"/scans/{scan_id}", headers=auth("curator"), json={"up_axis": "auto"})
    assert patched.status_code == 200, patched.text
    assert patched.json()["up_axis"] is None and "analysis_job" not in patched.json()["links"]
    for body, status in (({"up_axis": "up"}, 422), ({"units": "parsec"}, 422), ({}, 422)):
        response = client.patch(f"/scans/{scan_id}", headers=auth("curator"), json=body)
        assert response.status_code == status, (body, response.text)
        assert response.headers["content-type"] == "application/problem+json"
    anonymous = client.patch(f"/scans/{scan_id}", json={"up_axis": "+x"})
    assert anonymous.status_code == 401
    assert (
        client.patch("/scans/nope", headers=auth("curator"), json={"up_axis": "+x"}).status_code
        == 404
    )

    job = _wait_job(
        client, client.post(f"/scans/{scan_id}/analyses", headers=auth("researcher")).json()["id"]
    )
    assert job["status"] == "succeeded", job
    summary = client.get(f"/scans/{scan_id}/analysis").json()["summary"]
    assert summary["up_axis"]["axis"] == "+z" and summary["up_axis"]["source"] == "estimate"
    camera_before = summary["best_view"]["camera"]["up"]

    # analysed: a change queues a new analysis, drawn with the curator's axis
    patched = client.patch(f"/scans/{scan_id}", headers=auth("curator"), json={"up_axis": "-z"})
    assert patched.status_code == 200 and patched.json()["up_axis"] == "-z"
    job_link = patched.json()["links"]["analysis_job"]
    assert patched.headers["location"] == job_link
    assert _wait_job(client, job_link.rsplit("/", 1)[1])["status"] == "succeeded"
    summary = client.get(f"/scans/{scan_id}/analysis").json()["summary"]
    assert summary["up_axis"] == {"axis": "-z", "source": "curator", "reason": "set on the scan"}
    assert summary["best_view"]["camera"]["up"] != camera_before
    # the same value again changes nothing and queues nothing
    again = client.patch(f"/scans/{scan_id}", headers=auth("curator"), json={"up_axis": "-z"})
    assert "analysis_job" not in again.json()["links"]
