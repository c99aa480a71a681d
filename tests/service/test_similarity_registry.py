"""The similarity-method registry is the one place a method is added: the API's ``method``
parameter, the stored descriptor map, the ranking and the bench all follow it. A toy
method added here (one module's worth of functions and one registry entry, no migration)
is analysed, stored, ranked and served."""

from __future__ import annotations

import hashlib
import uuid

import numpy as np
from fastapi.testclient import TestClient

from bench.eval.methods import REGISTRY
from service.jobs.models import Job, JobStatus
from service.scans.models import Scan, ScanStatus
from service.similarity.service import SimilarityService
from synthetic import MouldingSpec, generate_moulding
from workers.geometry.analysis import analyse_mesh
from workers.geometry.retrieval import l1_distances
from workers.geometry.retrieval_methods import (
    DESCRIPTORS,
    METHODS,
    Descriptor,
    RankingMethod,
    registered,
)

# --- the toy method: its whole "module" -----------------------------------------------------


def _extent(mesh) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The bounding box's sides, sorted: a deliberately crude shape descriptor."""
    return np.sort(np.ptp(mesh.vertices, axis=0))


TOY_DESCRIPTOR = Descriptor("toy_extent", _extent, "bounding-box sides")
TOY_METHOD = RankingMethod("toy-extent", "toy_extent", l1_distances, "box sides, L1")

# ---------------------------------------------------------------------------------------------


def test_the_api_method_parameter_lists_the_registry(client: TestClient) -> None:
    schema = client.get("/openapi.json").json()
    for path in ("/scans/{scan_id}/similar", "/searches/{search_id}"):
        parameters = schema["paths"][path]["get"]["parameters"]
        method = next(p for p in parameters if p["name"] == "method")
        assert method["schema"]["enum"] == list(METHODS)


def test_every_method_compares_a_registered_descriptor_and_the_bench_has_the_direct_ones() -> None:
    for name, method in METHODS.items():
        assert method.descriptor in DESCRIPTORS, name
        if not method.reranks and not method.learns:
            assert name in REGISTRY["retrieval"], name


def test_a_toy_method_is_analysed_stored_ranked_and_served(
    client: TestClient, session_factory
) -> None:  # type: ignore[no-untyped-def]
    assert client.get("/scans/x/similar", params={"method": "toy-extent"}).status_code == 422
    meshes = {
        "long": MouldingSpec(pattern="fret", repeats=6, target_vertices=2_000, seed=1),
        "long-too": MouldingSpec(pattern="fret", repeats=5.8, target_vertices=2_000, seed=2),
        "short": MouldingSpec(pattern="fret", repeats=2, target_vertices=2_000, seed=3),
    }
    with registered(TOY_DESCRIPTOR, TOY_METHOD):
        scan_ids = {}
        with session_factory() as session:
            service = SimilarityService(session, "https://example.org/")
            for name, spec in meshes.items():
                mesh = generate_moulding(spec)
                analysis = analyse_mesh(mesh.vertices, mesh.faces, viewpoints=12, view_size=64)
                assert "toy_extent" in analysis.summary["descriptors"]
                scan = Scan(
                    sha256=hashlib.sha256(name.encode()).hexdigest(), filename=f"{name}.ply",
                    format="ply", size_bytes=1, status=ScanStatus.ready,
                )  # fmt: skip
                job = Job(id=str(uuid.uuid4()), kind="analysis", status=JobStatus.succeeded)
                session.add_all([scan, job])
                session.flush()
                job.scan_id = scan.id
                service.store_features(
                    scan.id,
                    job.id,
                    descriptors=analysis.summary["descriptors"],
                    flat_boundary_fraction=analysis.summary["flat_boundary"]["fraction"],
                    best_view_sha256="0" * 64,
                )
                scan_ids[name] = scan.id
            session.commit()
        response = client.get(f"/scans/{scan_ids['long']}/similar", params={"method": "toy-extent"})
        assert response.status_code == 200, response.text
        ranked = [item["scan_id"] for item in response.json()["items"]]
        assert ranked == [scan_ids["long-too"], scan_ids["short"]]
        # a method registered after these analyses: a 409 that says what to do, not a 500
        later = Descriptor("toy_later", TOY_DESCRIPTOR.compute, "registered after the analyses")
        with registered(later, RankingMethod("toy-later", "toy_later", l1_distances, "later")):
            stale = client.get(f"/scans/{scan_ids['long']}/similar", params={"method": "toy-later"})
            assert stale.status_code == 409, stale.text
            assert "analyse the scan again" in stale.json()["detail"]
    # gone with its registration; the stored vectors stay harmless in the map
    assert (
        client.get(
            f"/scans/{scan_ids['long']}/similar", params={"method": "toy-extent"}
        ).status_code
        == 422
    )
    assert client.get(f"/scans/{scan_ids['long']}/similar").status_code == 200
