"""Restoration jobs over the API with a real worker: a motif cut from a moulding scan, a
refusal to cut a shape with no repetition, and digital paint peeling."""

from __future__ import annotations

import io
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import trimesh
from fastapi.testclient import TestClient

from synthetic import MouldingSpec, generate_moulding
from tests.service.test_analysis import _wait_job
from tests.service.test_scans import upload, wait_ingested

Auth = Callable[[str], dict[str, str]]


def _ready_scan(client: TestClient, auth: Auth, path: Path, **fields: str) -> str:
    scan_id = upload(client, auth, path, **fields).json()["id"]
    assert wait_ingested(client, scan_id)["status"] == "ready"
    return scan_id  # type: ignore[no-any-return]


@pytest.fixture
def egg_and_dart(tmp_path: Path) -> tuple[Path, dict]:  # type: ignore[type-arg]
    generated = generate_moulding(
        MouldingSpec(
            pattern="egg-and-dart", period_mm=40, repeats=5, target_vertices=15_000, seed=7
        )
    )
    return generated.save(tmp_path, "egg")["mesh"], generated.truth


def test_a_motif_is_cut_from_a_moulding(
    client: TestClient,
    auth: Auth,
    worker,
    egg_and_dart,  # type: ignore[no-untyped-def]
) -> None:
    path, truth = egg_and_dart
    scan_id = _ready_scan(client, auth, path, units="mm")
    posted = client.post(f"/scans/{scan_id}/segmentations", headers=auth("fabricator"), json={})
    assert posted.status_code == 202, posted.text
    assert posted.headers["location"] == f"/jobs/{posted.json()['id']}"
    job = _wait_job(client, posted.json()["id"], headers=auth("curator"))
    assert job["status"] == "succeeded", job
    result = job["result"]
    assert result["found"] is True and result["confidence"] > 0.5
    assert result["path"] in ("descriptor-ransac", "axial-shift")
    assert abs(result["period_mm"] - truth["period_mm"]) / truth["period_mm"] < 0.02
    normal = np.asarray(result["planes"][0]["normal"])
    assert abs(abs(normal @ np.asarray(truth["axis"]["direction"])) - 1) < 0.01
    assert len(result["repetitions_mm"]) >= 4
    files = {f["name"] for f in job["files"]}
    assert {"motif.ply", "motif.stl", "preview.png", "segmentation.json"} <= files
    stl = client.get(f"/jobs/{job['id']}/files/motif.stl", headers=auth("curator"))
    assert stl.status_code == 200
    motif = trimesh.load(io.BytesIO(stl.content), file_type="stl")
    extent = np.ptp(motif.vertices @ np.asarray(truth["axis"]["direction"]))
    assert abs(extent - truth["period_mm"]) / truth["period_mm"] < 0.05
    # the motif is a derived file of the scan in the graph of those who may see the cut
    turtle = {"Accept": "text/turtle"}
    assert "motif.stl" in client.get(f"/scans/{scan_id}", headers=auth("curator") | turtle).text
    assert "motif.stl" not in client.get(f"/scans/{scan_id}", headers=turtle).text


def test_no_motif_is_claimed_on_a_plain_moulding(
    client: TestClient,
    auth: Auth,
    worker,
    tmp_path: Path,  # type: ignore[no-untyped-def]
) -> None:
    plain = generate_moulding(MouldingSpec(pattern="plain", target_vertices=8_000, seed=3))
    scan_id = _ready_scan(client, auth, plain.save(tmp_path, "plain")["mesh"])
    posted = client.post(f"/scans/{scan_id}/segmentations", headers=auth("researcher"), json={})
    job = _wait_job(client, posted.json()["id"], headers=auth("curator"))
    assert job["status"] == "succeeded"
    assert job["result"]["found"] is False and job["result"]["confidence"] < 0.5
    assert job["result"]["message"]
    assert "motif.stl" not in {f["name"] for f in job["files"]}


def test_paint_peeling_job(
    client: TestClient,
    auth: Auth,
    worker,
    tmp_path: Path,  # type: ignore[no-untyped-def]
) -> None:
    painted = generate_moulding(
        MouldingSpec(pattern="bead-and-reel", paint_layers=3, target_vertices=6_000, seed=5)
    )
    scan_id = _ready_scan(client, auth, painted.save(tmp_path, "painted")["mesh"])
    posted = client.post(
        f"/scans/{scan_id}/enhancements", headers=auth("curator"), json={"preset": "strong"}
    )
    assert posted.status_code == 202, posted.text
    job = _wait_job(client, posted.json()["id"], headers=auth("curator"))
    assert job["status"] == "succeeded", job
    assert job["result"]["scales"] >= 2 and job["result"]["displacement_mm"]["max"] > 0
    files = {f["name"] for f in job["files"]}
    assert {"enhanced.ply", "before.png", "after.png"} <= files
    ply = client.get(f"/jobs/{job['id']}/files/enhanced.ply", headers=auth("curator"))
    enhanced = trimesh.load(io.BytesIO(ply.content), file_type="ply", process=False)
    assert len(enhanced.vertices) == len(painted.vertices)
    # every coefficient 1 gives the scan back
    identity = client.post(
        f"/scans/{scan_id}/enhancements",
        headers=auth("curator"),
        json={"coefficients": [1.0] * job["result"]["scales"]},
    )
    done = _wait_job(client, identity.json()["id"], headers=auth("curator"))
    assert done["status"] == "succeeded"
    assert done["result"]["displacement_mm"]["max"] < 1e-6


def test_bad_restoration_requests_are_refused(
    client: TestClient,
    auth: Auth,
    worker,
    egg_and_dart,  # type: ignore[no-untyped-def]
) -> None:
    path, _ = egg_and_dart
    scan_id = _ready_scan(client, auth, path)
    key = auth("researcher")
    assert client.post("/scans/nope/segmentations", headers=key, json={}).status_code == 404
    for body, words in (
        ({"anchor": 10**9}, "does not exist"),
        ({"anchor": -1}, "negative"),
        ({"anchor": [0, 0]}, "three finite"),
        ({"anchor": [1e9, 0, 0]}, "outside the scan"),
        ({"anchor": "middle"}, "anchor"),
        ({"params": {"ransac_iterations": 0}}, "ransac_iterations"),
        ({"colour": "red"}, "colour"),
    ):
        response = client.post(f"/scans/{scan_id}/segmentations", headers=key, json=body)
        assert response.status_code == 422, (body, response.text)
        assert words in response.text, (body, response.text)
    for body in ({}, {"preset": "medium"}, {"preset": "strong", "coefficients": [1]},
                 {"coefficients": []}, {"coefficients": [1e9]}):  # fmt: skip
        response = client.post(f"/scans/{scan_id}/enhancements", headers=key, json=body)
        assert response.status_code == 422, (body, response.text)
    assert (
        client.get(
            "/jobs", params={"scan_id": scan_id, "kind": "segmentation"}, headers=auth("curator")
        ).json()["total"]
        == 0
    )
