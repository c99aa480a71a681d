"""The learned ranking (``method=learned``, the default of ``/similar``): fitted on the
collection's curated patterns, the query's own label left out, refitted when a label
changes; appearance's order until two patterns have two labelled scans each."""

from __future__ import annotations

import hashlib
import uuid

import numpy as np
from fastapi.testclient import TestClient

from service.jobs.models import Job, JobStatus
from service.objects.models import HeritageObject, ObjectScan
from service.scans.models import Scan, ScanStatus
from service.similarity.service import SimilarityService
from workers.geometry.retrieval_methods import DESCRIPTORS, METHODS

WIDTH = 288  # the appearance vector: strip-sift (256) + saliency histogram (32)


def _vectors(rng: np.random.Generator, pattern_axis: float) -> dict[str, list[float]]:
    """Descriptors where the pattern shows on one coordinate and noise dominates the rest."""
    appearance = np.abs(rng.normal(0.0, 0.2, WIDTH))
    appearance[0] = pattern_axis + rng.normal(0.0, 0.01)
    out = {key: list(np.abs(rng.normal(0.0, 1.0, 64))) for key in DESCRIPTORS}
    out["appearance"] = list(appearance)
    return out


def _plant(session, rng, name: str, axis: float, pattern: str | None) -> str:  # type: ignore[no-untyped-def]
    scan = Scan(
        sha256=hashlib.sha256(name.encode()).hexdigest(), filename=f"{name}.ply", format="ply",
        size_bytes=1, status=ScanStatus.ready,
    )  # fmt: skip
    job = Job(id=str(uuid.uuid4()), kind="analysis", status=JobStatus.succeeded)
    session.add_all([scan, job])
    session.flush()
    job.scan_id = scan.id
    SimilarityService(session, "https://example.org/").store_features(
        scan.id, job.id, descriptors=_vectors(rng, axis), flat_boundary_fraction=0.0,
        best_view_sha256="0" * 64,
    )  # fmt: skip
    if pattern is not None:
        obj = HeritageObject(
            kind="moulding", title=name, accession_id=f"ACC-{name}",
            record={"kind": "moulding", "title": name, "patterns": [pattern]},
        )  # fmt: skip
        session.add(obj)
        session.flush()
        session.add(ObjectScan(object_id=obj.id, scan_id=scan.id))
    return scan.id


def test_learned_ranking_follows_the_curated_patterns(client: TestClient, session_factory) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(7)
    ids: dict[str, str] = {}
    with session_factory() as session:
        for i in range(4):
            ids[f"fret-{i}"] = _plant(session, rng, f"fret-{i}", 0.0, "fret")
            ids[f"rope-{i}"] = _plant(session, rng, f"rope-{i}", 1.0, "rope")
        ids["query"] = _plant(session, rng, "query", 1.0, None)  # a rope nobody labelled
        session.commit()

    def ranked(method: str | None = None) -> list[str]:
        params = {"k": 8} | ({"method": method} if method else {})
        response = client.get(f"/scans/{ids['query']}/similar", params=params)
        assert response.status_code == 200, response.text
        body = response.json()
        assert body["method"] == (method or "learned")
        return [item["scan_id"] for item in body["items"]]

    ropes = {ids[f"rope-{i}"] for i in range(4)}
    learned = ranked()
    assert set(learned[:4]) == ropes  # along the learned axis the noise no longer counts
    plain = ranked("appearance")
    assert set(plain[:4]) != ropes  # in the raw vector the noise decides
    assert METHODS["learned"].learns and not METHODS["appearance"].learns

    # a label changes: the ranking is refitted, not served from the cache
    with session_factory() as session:
        for i in range(4):
            link = session.query(ObjectScan).filter_by(scan_id=ids[f"rope-{i}"]).one()
            obj = session.get(HeritageObject, link.object_id)
            obj.record = {**obj.record, "patterns": ["fret"]}
        session.commit()
    relabelled = ranked()
    # one pattern left: nothing to separate, so appearance's order (the fallback)
    assert relabelled == plain
