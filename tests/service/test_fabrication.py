"""Fabrication orders over HTTP with a real worker: a run with a corner and printer-sized
pieces from a segmented motif, a mould with its box, a running-mould profile; and orders that
can never print, refused with a reason."""

from __future__ import annotations

import io
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import trimesh
from fastapi.testclient import TestClient

from synthetic import MouldingSpec, generate_moulding
from tests.conftest import wait_for
from tests.service.test_analysis import _wait_job
from tests.service.test_motifs import _ready_scan
from workers.geometry.fabrication.printer import placement

Auth = Callable[[str], dict[str, str]]
SMALL_PRINTER = [120.0, 100.0, 100.0]


@pytest.fixture
def segmented(client: TestClient, auth: Auth, worker, tmp_path: Path) -> dict[str, Any]:  # type: ignore[no-untyped-def]
    spec = MouldingSpec(
        pattern="egg-and-dart", period_mm=40, repeats=5, target_vertices=12_000, seed=7
    )
    scan_id = _ready_scan(
        client, auth, generate_moulding(spec).save(tmp_path, "egg")["mesh"], units="mm"
    )
    posted = client.post(f"/scans/{scan_id}/segmentations", headers=auth("fabricator"), json={})
    job = _wait_job(client, posted.json()["id"], headers=auth("curator"))
    assert job["status"] == "succeeded" and job["result"]["found"], job
    period = job["result"]["period_mm"]
    return {"scan_id": scan_id, "segmentation_id": job["id"], "period": period}


def _order(client: TestClient, auth: Auth, role: str = "fabricator", **body: Any):  # type: ignore[no-untyped-def]
    return client.post("/fabrication-jobs", headers=auth(role), json=body)


def _finished(client: TestClient, job_id: str, auth: Auth, role: str = "fabricator") -> Any:
    def done() -> Any:
        # an order is its requester's (and the curators'): ``role`` is who placed it
        response = client.get(f"/fabrication-jobs/{job_id}", headers=auth(role))
        if response.status_code == 200 and response.json()["status"] in ("queued", "running"):
            return None
        return response

    return wait_for(done, timeout=300, interval=0.5, what=f"fabrication job {job_id}")


def _printable_files(
    client: TestClient,
    job: dict[str, Any],
    build_volume: list[float],
    auth: Auth,
    role: str = "fabricator",
) -> None:
    key = auth(role)
    for piece in job["result"]["pieces"]:
        assert piece["validation"]["printable"] is True or piece["role"] == "cast", piece
        stl = client.get(piece["files"]["stl"], headers=key)
        assert stl.status_code == 200 and stl.headers["content-type"].startswith("model/stl")
        mesh = trimesh.load(io.BytesIO(stl.content), file_type="stl")
        assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
        assert mesh.volume == pytest.approx(piece["volume_mm3"], rel=1e-3)  # float32 STL
        if piece["role"] == "print":
            assert placement(mesh.extents, tuple(build_volume)) is not None  # type: ignore[arg-type]
            assert piece["estimate"]["hours"] > 0 and piece["estimate"]["material_g"] > 0
        package = zipfile.ZipFile(
            io.BytesIO(client.get(piece["files"]["3mf"], headers=key).content)
        )
        assert "3D/3dmodel.model" in package.namelist()
        assert client.get(piece["files"]["png"], headers=key).content[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_run_with_a_corner_is_printed_in_pieces_that_fit(
    client: TestClient, auth: Auth, segmented: dict[str, Any]
) -> None:
    period = segmented["period"]
    posted = _order(
        client,
        auth,
        source={"segmentation_id": segmented["segmentation_id"]},
        product="run",
        parameters={
            "length_mm": 3.5 * period,
            "corner_angle_deg": 135,
            "build_volume_mm": SMALL_PRINTER,
            "pins": True,
        },
    )
    assert posted.status_code == 202, posted.text
    assert posted.headers["location"] == f"/fabrication-jobs/{posted.json()['id']}"
    response = _finished(client, posted.json()["id"], auth)
    assert response.status_code == 200, response.text
    job = response.json()
    result = job["result"]
    assert result["run"]["repeats"] == pytest.approx(3.5)
    assert result["corner"]["angle_deg"] == 135
    runs = [p for p in result["pieces"] if p["name"].startswith("run")]
    assert len(runs) >= 2  # 140 mm of run cannot lie on a 120 x 100 mm bed with its pins
    _printable_files(client, job, SMALL_PRINTER, auth)
    workflows = result["workflows"]
    assert workflows["moulds"]["casts"] == 4 and workflows["direct"]["pieces"] >= 2
    assert workflows["direct"]["print_hours"] > workflows["moulds"]["print_hours"]
    names = {f["name"] for f in job["files"]}
    assert {"order.3mf", "fabrication.json"} <= names
    # the printed files join the scan's graph as derived digital objects, for those who may
    # see the order (its fabricator's and the curators'), not for anyone else
    scan_url = f"/scans/{segmented['scan_id']}"
    graph = client.get(scan_url, headers=auth("curator") | {"Accept": "text/turtle"}).text
    assert "order.3mf" in graph
    assert "order.3mf" not in client.get(scan_url, headers={"Accept": "text/turtle"}).text


def test_pieces_volumes_add_up_and_a_mould_comes_with_its_box(
    client: TestClient, auth: Auth, segmented: dict[str, Any]
) -> None:
    source = {"segmentation_id": segmented["segmentation_id"]}
    ordered = _order(client, auth, source=source, product="motif")
    motif = _finished(client, ordered.json()["id"], auth)
    assert motif.status_code == 200, motif.text
    [whole] = motif.json()["result"]["pieces"]
    split = _order(
        client,
        auth,
        role="curator",
        source=source,
        product="pieces",
        parameters={"build_volume_mm": [30.0, 80.0, 80.0], "pins": False},
    )
    assert split.status_code == 202, split.text
    pieces = _finished(client, split.json()["id"], auth, role="curator").json()
    volumes = [p["volume_mm3"] for p in pieces["result"]["pieces"]]
    assert len(volumes) >= 2
    assert sum(volumes) == pytest.approx(whole["volume_mm3"], rel=1e-3)
    _printable_files(client, pieces, [30.0, 80.0, 80.0], auth, role="curator")
    # the curator's order is not the fabricator's to see
    hidden = client.get(f"/fabrication-jobs/{split.json()['id']}", headers=auth("fabricator"))
    assert hidden.status_code == 404

    mould = _order(
        client, auth, source=source, product="mould", parameters={"mould_box": True, "wall_mm": 8}
    )
    job = _finished(client, mould.json()["id"], auth).json()
    roles = sorted(p["role"] for p in job["result"]["pieces"])
    assert roles == ["cast", "print", "print"]  # negative, master, box
    cavity = job["result"]["mould"]["cavity_mm3"]
    assert cavity == pytest.approx(whole["volume_mm3"], rel=0.01)
    _printable_files(client, job, [250.0, 210.0, 210.0], auth)

    # undercut ornament: a two-part mould, halves keyed at a parting plane
    two = _order(
        client, auth, source=source, product="mould", parameters={"mould_parts": 2, "wall_mm": 8}
    )
    halves = _finished(client, two.json()["id"], auth).json()
    cast = [p for p in halves["result"]["pieces"] if p["role"] == "cast"]
    assert [p["name"] for p in cast] == ["mould-lower", "mould-upper"]
    assert halves["result"]["mould"]["parts"] == 2 and "parting_y_mm" in halves["result"]["mould"]
    one_piece = next(p for p in job["result"]["pieces"] if p["role"] == "cast")["volume_mm3"]
    assert sum(p["volume_mm3"] for p in cast) == pytest.approx(one_piece, rel=1e-3)
    _printable_files(client, halves, [250.0, 210.0, 210.0], auth)


def test_a_running_mould_profile_from_a_polyline_and_from_the_scan(
    client: TestClient, auth: Auth, segmented: dict[str, Any]
) -> None:
    ogee = [[0.0, 0.0], [4.0, 0.0], [4.0, 6.0], [12.0, 14.0], [20.0, 18.0], [24.0, 30.0]]
    given = _order(
        client,
        auth,
        source={"scan_id": segmented["scan_id"]},
        product="profile",
        parameters={"profile": ogee, "profile_thickness_mm": 4.0},
    )
    job = _finished(client, given.json()["id"], auth).json()
    [plate] = job["result"]["pieces"]
    # the polyline is in mm whatever the scan's units; a scan in cm is cut 10 x larger
    in_cm = _order(
        client,
        auth,
        source={"scan_id": segmented["scan_id"]},
        product="profile",
        parameters={"scan_units": "cm"},
    )
    points_cm = np.asarray(
        _finished(client, in_cm.json()["id"], auth).json()["result"]["profile_points"]
    )
    assert plate["size_mm"][2] == pytest.approx(4.0)
    _printable_files(client, job, [250.0, 210.0, 210.0], auth)
    cut = _order(client, auth, source={"scan_id": segmented["scan_id"]}, product="profile")
    job = _finished(client, cut.json()["id"], auth).json()
    points = np.asarray(job["result"]["profile_points"])
    assert len(points) >= 4 and np.ptp(points[:, 1]) > 40  # the moulding's height
    assert np.ptp(points_cm[:, 1]) == pytest.approx(10 * np.ptp(points[:, 1]), rel=0.01)
    _printable_files(client, job, [250.0, 210.0, 210.0], auth)


def test_orders_that_cannot_print_are_refused_with_a_reason(
    client: TestClient, auth: Auth, segmented: dict[str, Any]
) -> None:
    period = segmented["period"]
    motif = {"segmentation_id": segmented["segmentation_id"]}
    short = _order(client, auth, source=motif, product="run", parameters={"length_mm": period / 2})
    assert short.status_code == 422 and "shorter than one motif" in short.json()["detail"]
    crossing = [[0, 0], [10, 10], [10, 0], [0, 10]]
    crossed = _order(
        client, auth, source=motif, product="profile", parameters={"profile": crossing}
    )
    assert crossed.status_code == 422 and "crosses itself" in crossed.json()["detail"]
    no_period = _order(client, auth, source={"scan_id": segmented["scan_id"]}, product="run")
    assert no_period.status_code == 422 and "segmentation" in no_period.json()["detail"]
    both = _order(client, auth, source={**motif, "scan_id": segmented["scan_id"]}, product="motif")
    assert both.status_code == 422 and "exactly one" in both.text
    assert _order(client, auth, source=motif, product="statue").status_code == 422
    for bad in ({"mould_parts": 3}, {"pin_clearance_mm": -0.1}, {"pin_chamfer_mm": 9}):
        refused_now = _order(client, auth, source=motif, product="mould", parameters=bad)
        assert refused_now.status_code == 422, bad
    unknown = _order(client, auth, source={"segmentation_id": "nope"}, product="motif")
    assert unknown.status_code == 404
    assert _order(client, auth, role="researcher", source=motif, product="motif").status_code == 403
    assert client.post("/fabrication-jobs", json={}).status_code == 401
    assert client.get("/fabrication-jobs/nope").status_code == 404
    # known only once the motif is made: a build volume below the thinnest slab
    tiny = _order(
        client, auth, source=motif, product="pieces", parameters={"build_volume_mm": [4, 4, 4]}
    )
    assert tiny.status_code == 202
    refused = _finished(client, tiny.json()["id"], auth)
    assert refused.status_code == 422
    assert "cannot be printed" in refused.json()["detail"] and "slab" in refused.json()["detail"]
    failed = client.get(f"/jobs/{tiny.json()['id']}", headers=auth("fabricator")).json()
    assert failed["status"] == "failed" and failed["files"] == []  # nothing half-written
