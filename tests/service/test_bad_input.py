"""Bad input gets a clear 4xx problem (or a rejected scan with the reason) and leaves
nothing behind: no blob, no staging file, no row. No input produces a 500."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from service.app import create_app
from tests.service.test_scans import upload, wait_ingested
from tests.support import meshes

REFUSED_AT_UPLOAD: dict[str, tuple[Callable[[Path], Path], str, int, str]] = {
    # case: (writer, upload name, status, fragment of the detail)
    "empty file": (meshes.write_empty_file, "empty.ply", 422, "empty"),
    "truncated binary PLY": (meshes.write_truncated_binary_ply, "cut.ply", 422, "truncated"),
    "10^12 vertices announced": (
        lambda p: meshes.write_ply_header_with_vertex_count(p, 10**12),
        "huge.ply",
        422,
        "1,000,000,000,000 vertices",
    ),
    "PNG renamed .ply": (meshes.write_png_renamed_ply, "photo.ply", 422, "PNG"),
    "unknown extension": (
        lambda p: meshes.write_ply(p, *meshes.box_mesh()),
        "box.xyz",
        415,
        ".ply",
    ),
    "no extension": (lambda p: meshes.write_ply(p, *meshes.box_mesh()), "box", 415, ".ply"),
    "path in filename": (
        lambda p: meshes.write_ply(p, *meshes.box_mesh()),
        "../../etc/box.ply",
        422,
        "plain file name",
    ),
    "backslash path": (
        lambda p: meshes.write_ply(p, *meshes.box_mesh()),
        "..\\box.ply",
        422,
        "plain file name",
    ),
    "GLB with bad magic": (meshes.write_glb_with_bad_magic, "bad.glb", 422, "glTF"),
    "point cloud": (meshes.write_point_cloud_ply, "points.ply", 422, "Poisson reconstruction"),
    "STL of the wrong size": (meshes.write_stl_with_wrong_size, "short.stl", 422, "STL"),
}

REJECTED_BY_INGEST: dict[str, tuple[Callable[[Path], Path], str, str]] = {
    "NaN/Inf coordinates": (meshes.write_ply_with_nan, "nan.ply", "NaN"),
    "face index past the vertex list": (
        meshes.write_ply_with_face_index_past_end,
        "past.ply",
        "99",
    ),
    "GLB with no mesh": (meshes.write_glb_without_mesh, "empty.glb", "no triangle mesh"),
    "OBJ index past end": (meshes.write_obj_with_index_past_end, "past.obj", "42"),
}


def _rows(client: TestClient) -> tuple[int, int]:
    return client.get("/scans").json()["total"], client.get("/jobs").json()["total"]


def assert_problem(response, status: int, fragment: str) -> None:  # type: ignore[no-untyped-def]
    assert response.status_code == status, response.text
    assert response.headers["content-type"] == "application/problem+json"
    body = response.json()
    assert body["status"] == status and body["type"].startswith("https://")
    assert fragment.lower() in body["detail"].lower(), body["detail"]


@pytest.mark.parametrize("case", sorted(REFUSED_AT_UPLOAD))
def test_refused_at_upload_and_nothing_left(client, auth, blob_files, tmp_path, case) -> None:  # type: ignore[no-untyped-def]
    writer, name, status, fragment = REFUSED_AT_UPLOAD[case]
    path = writer(tmp_path / "input")
    assert_problem(upload(client, auth, path, name=name), status, fragment)
    assert blob_files() == []
    assert _rows(client) == (0, 0)


@pytest.mark.parametrize("case", sorted(REJECTED_BY_INGEST))
def test_rejected_by_ingest_with_the_reason(client, auth, worker, tmp_path, case) -> None:  # type: ignore[no-untyped-def]
    writer, name, fragment = REJECTED_BY_INGEST[case]
    response = upload(client, auth, writer(tmp_path / "input"), name=name)
    assert response.status_code == 201, response.text
    scan = wait_ingested(client, response.json()["id"])
    assert scan["status"] == "rejected"
    assert fragment.lower() in scan["reason"].lower(), scan["reason"]
    assert scan["vertex_count"] is None  # no half-written description
    job = client.get(scan["links"]["ingest_job"]).json()
    assert job["status"] == "failed" and job["error"]["detail"] == scan["reason"]
    assert job["files"] == []


def test_upload_over_the_limit_is_413_while_streaming(settings, auth, blob_files, tmp_path) -> None:  # type: ignore[no-untyped-def]
    small = settings.model_copy(update={"max_upload_bytes": 2000})
    path = meshes.write_ply(tmp_path / "box.ply", *meshes.box_mesh(8))
    assert path.stat().st_size > 2000
    with TestClient(create_app(small, sweep_jobs=False)) as client:
        response = upload(client, auth, path)
        assert_problem(response, 413, "2000")
        assert blob_files() == [] and _rows(client) == (0, 0)


@pytest.mark.parametrize(
    "request_kwargs",
    [
        {"content": b"not multipart", "headers": {"Content-Type": "text/plain"}},
        {
            "content": b"--x\r\nbroken",
            "headers": {"Content-Type": "multipart/form-data; boundary=x"},
        },
        {"files": {"other": ("a.ply", b"ply\n")}},
        {"files": [("file", ("a.ply", b"ply\n")), ("file", ("b.ply", b"ply\n"))]},
        {
            "data": {"units": "furlong"},
            "files": {"file": ("box.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")},
        },
        {"content": b"", "headers": {"Content-Type": "multipart/form-data"}},
    ],
)
def test_malformed_requests_are_4xx(client, auth, blob_files, request_kwargs) -> None:  # type: ignore[no-untyped-def]
    headers = {**auth("curator"), **request_kwargs.pop("headers", {})}
    response = client.post("/scans", headers=headers, **request_kwargs)
    assert 400 <= response.status_code < 500, response.text
    assert response.headers["content-type"] == "application/problem+json"
    assert blob_files() == [] and _rows(client) == (0, 0)
