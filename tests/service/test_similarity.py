"""Retrieval and enrichment over the API with a real worker: analysed scans are ranked, and
labelled neighbours suggest a pattern for an unlabelled one, which a curator decides."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from synthetic import MouldingSpec, generate_moulding
from tests.service.test_analysis import _wait_job
from tests.service.test_scans import upload, wait_ingested

Auth = Callable[[str], dict[str, str]]


def _analysed_scan(client: TestClient, auth: Auth, path: Path) -> str:
    scan_id = upload(client, auth, path).json()["id"]
    assert wait_ingested(client, scan_id)["status"] == "ready"
    job = client.post(f"/scans/{scan_id}/analyses", headers=auth("curator")).json()
    assert _wait_job(client, job["id"], headers=auth("curator"))["status"] == "succeeded"
    return scan_id


def _object(client: TestClient, auth: Auth, accession: str, scan_id: str, **record) -> str:  # type: ignore[no-untyped-def]
    body = {
        "kind": "moulding",
        "title": accession,
        "identifiers": [{"value": accession}],
        "scans": [{"scan": scan_id}],
        **record,
    }
    response = client.post("/objects", headers=auth("curator"), json=body)
    assert response.status_code == 201, response.text
    return response.json()["id"]


@pytest.fixture
def meshes(tmp_path: Path) -> dict[str, Path]:
    specs = {
        "egg-a": MouldingSpec(pattern="egg-and-dart", period_mm=50, target_vertices=4_000, seed=1),
        "egg-b": MouldingSpec(pattern="egg-and-dart", period_mm=45, target_vertices=4_000, seed=2),
        "fret": MouldingSpec(pattern="fret", period_mm=50, target_vertices=4_000, seed=3),
        "query": MouldingSpec(pattern="egg-and-dart", period_mm=48, target_vertices=4_000, seed=4),
        "mould": MouldingSpec(kind="mould", pattern="egg-and-dart", target_vertices=4_000, seed=5),
    }
    return {name: generate_moulding(s).save(tmp_path, name)["mesh"] for name, s in specs.items()}


def test_similar_scans_and_suggestions_from_labelled_neighbours(
    client: TestClient, auth: Auth, worker, meshes: dict[str, Path]
) -> None:  # type: ignore[no-untyped-def]
    labelled = {"patterns": ["egg-and-dart"], "motifs": ["dart", "egg"], "style": "regency"}
    scans = {}
    for name in ("egg-a", "egg-b", "fret"):
        scans[name] = _analysed_scan(client, auth, meshes[name])
        record = labelled if name != "fret" else {"patterns": ["fret"], "style": "regency"}
        _object(client, auth, f"ACC-{name}", scans[name], **record)

    # retrieval: ranked, nearest first, with links to the best views
    similar = client.get(f"/scans/{scans['egg-a']}/similar", params={"k": 5}).json()
    assert similar["method"] == "learned"  # the default (appearance's order: one pattern)
    assert {item["scan_id"] for item in similar["items"]} == {scans["egg-b"], scans["fret"]}
    distances = [item["distance"] for item in similar["items"]]
    assert distances == sorted(distances)
    assert similar["items"][0]["links"]["best_view"].endswith("/views/best.png")
    histogram = client.get(
        f"/scans/{scans['egg-a']}/similar", params={"method": "saliency-histogram"}
    )
    assert histogram.status_code == 200
    # re-ranking costs seconds of CPU: a key is needed to start it, not to read it once done
    by_flow = {"method": "siftflow"}
    anonymous = client.get(f"/scans/{scans['egg-a']}/similar", params=by_flow)
    assert anonymous.status_code == 401
    assert anonymous.headers["content-type"] == "application/problem+json"
    assert "needs an API key" in anonymous.json()["detail"]
    aligned = client.get(
        f"/scans/{scans['egg-a']}/similar", params=by_flow, headers=auth("researcher")
    ).json()
    assert aligned["method"] == "siftflow" and len(aligned["items"]) == 2
    assert aligned["cached"] is False and aligned["rerank"]["candidates"] == 2
    again = client.get(f"/scans/{scans['egg-a']}/similar", params=by_flow)
    assert again.status_code == 200 and again.json()["cached"] is True
    assert again.json()["items"] == aligned["items"]
    flow_distances = [item["distance"] for item in aligned["items"]]
    assert flow_distances == sorted(flow_distances) and all(d >= 0 for d in flow_distances)
    assert client.get(f"/scans/{scans['egg-a']}/similar", params={"method": "x"}).status_code == 422

    # an unlabelled scan of an undescribed object: its object gets the suggestions
    query_scan = _analysed_scan(client, auth, meshes["query"])
    # the collection changed: the cached ranking is not served any more
    assert client.get(f"/scans/{scans['egg-a']}/similar", params=by_flow).status_code == 401
    target = _object(client, auth, "ACC-query", query_scan)
    suggestions = client.get(f"/objects/{target}/suggestions").json()
    facets = {(s["facet"], s["term"]) for s in suggestions}
    assert ("style", "regency") in facets  # every labelled neighbour agrees
    assert any(facet == "patterns" for facet, _ in facets)  # a calibrated vote made it too
    for s in suggestions:
        assert s["status"] == "pending" and s["confidence"] >= 0.5
        if s["facet"] == "kind":  # the scan had no record yet: its shape says moulding
            assert (s["term"], s["method"]) == ("moulding", "flat-boundary-fraction")
            continue
        assert s["method"] == "appearance-knn" and s["neighbours"]
        assert set(s["neighbours"]) <= set(scans.values())
        # the evidence a curator reviews: the whole vote, the neighbours nearest first with
        # their distances, terms and best views, and the method's version
        evidence = s["evidence"]
        assert evidence["method_version"] == "appearance 1"
        votes = {v["term"]: v for v in evidence["votes"]}
        assert all(0 < v["share"] <= 1 for v in votes.values())  # a neighbour may carry many
        # pattern votes are calibrated (the share kept beside it); other facets are not
        calibrated = s["facet"] == "patterns"
        assert (evidence["calibration"] is not None) == calibrated
        scored = votes[s["term"]]["confidence" if calibrated else "share"]
        assert scored == pytest.approx(s["confidence"], abs=1e-4)
        assert all((v["confidence"] is not None) == calibrated for v in votes.values())
        voters = evidence["neighbours"]
        assert {n["scan_id"] for n in voters} <= set(scans.values())
        assert [n["distance"] for n in voters] == sorted(n["distance"] for n in voters)
        for n in voters:
            assert n["best_view"] == f"/scans/{n['scan_id']}/views/best.png"
            assert client.get(n["best_view"]).headers["content-type"] == "image/png"
        carriers = {n["scan_id"] for n in voters if s["term"] in n["terms"]}
        assert set(s["neighbours"]) == carriers
    style = next(s for s in suggestions if s["facet"] == "style")

    # a curator accepts one: it becomes a curated statement
    accepted = client.post(
        f"/objects/{target}/suggestions/{style['id']}/accept", headers=auth("curator")
    )
    assert accepted.status_code == 200, accepted.text
    assert client.get(f"/objects/{target}").json()["record"]["style"] == "regency"
    # and rejects another: kept as rejected, never suggested again
    others = [s for s in client.get(f"/objects/{target}/suggestions").json()]
    if others:
        rejected = client.post(
            f"/objects/{target}/suggestions/{others[0]['id']}/reject", headers=auth("curator")
        )
        assert rejected.status_code == 200 and rejected.json()["status"] == "rejected"
        again = client.post(f"/objects/{target}/suggestions", headers=auth("researcher")).json()
        assert all(
            (s["facet"], s["term"]) != (others[0]["facet"], others[0]["term"]) for s in again
        )
    # a suggestion of another object cannot be decided here
    assert (
        client.post(
            f"/objects/{target}/suggestions/nope/accept", headers=auth("curator")
        ).status_code
        == 404
    )
    assert client.post(f"/objects/{target}/suggestions").status_code == 401


def test_a_mould_recorded_as_a_moulding_gets_a_kind_suggestion(
    client: TestClient, auth: Auth, worker, meshes: dict[str, Path]
) -> None:  # type: ignore[no-untyped-def]
    scan_id = upload(client, auth, meshes["mould"]).json()["id"]
    assert wait_ingested(client, scan_id)["status"] == "ready"
    target = _object(client, auth, "ACC-mould", scan_id)  # recorded as a moulding
    job = client.post(f"/scans/{scan_id}/analyses", headers=auth("curator")).json()
    assert _wait_job(client, job["id"], headers=auth("curator"))["status"] == "succeeded"
    analysis = client.get(f"/scans/{scan_id}/analysis").json()["summary"]
    assert analysis["flat_boundary"]["mould_probability"] > 0.5
    kinds = [s for s in client.get(f"/objects/{target}/suggestions").json() if s["facet"] == "kind"]
    assert len(kinds) == 1 and kinds[0]["term"] == "mould"
    assert kinds[0]["method"] == "flat-boundary-fraction" and kinds[0]["confidence"] > 0.5
    accepted = client.post(
        f"/objects/{target}/suggestions/{kinds[0]['id']}/accept", headers=auth("curator")
    )
    assert accepted.status_code == 200
    assert client.get(f"/objects/{target}").json()["record"]["kind"] == "mould"


def test_similar_needs_an_analysed_scan(client: TestClient, auth: Auth, worker, meshes) -> None:  # type: ignore[no-untyped-def]
    assert client.get("/scans/nope/similar").status_code == 404
    scan_id = upload(client, auth, meshes["fret"]).json()["id"]
    wait_ingested(client, scan_id)
    response = client.get(f"/scans/{scan_id}/similar")
    assert response.status_code == 409
    assert "not been analysed" in response.json()["detail"]


def test_one_client_runs_a_bounded_number_of_re_rankings_at_once(
    settings, auth: Auth, worker, meshes: dict[str, Path], client: TestClient
) -> None:  # type: ignore[no-untyped-def]
    from service.app import create_app
    from service.similarity.admission import COSTLY_QUERIES

    scans = [_analysed_scan(client, auth, meshes[name]) for name in ("egg-a", "fret")]
    open_to_all = settings.model_copy(
        update={"costly_similarity_anonymous": True, "similarity_cache_entries": 0}
    )
    with TestClient(create_app(open_to_all, sweep_jobs=False)) as anonymous:
        path, params = f"/scans/{scans[0]}/similar", {"method": "siftflow"}
        # this address already has its one re-ranking running
        with COSTLY_QUERIES.admit("address:testclient", 1):
            busy = anonymous.get(path, params=params)
            assert busy.status_code == 429 and busy.headers["retry-after"] == "1"
            assert "at most 1 at once" in busy.json()["detail"]
            # a method that does not re-rank is not limited
            assert anonymous.get(path, params={"method": "d2"}).status_code == 200
        assert anonymous.get(path, params=params).status_code == 200
        assert COSTLY_QUERIES.running("address:testclient") == 0  # released after the query


def test_the_ranking_cache_forgets_the_least_recently_used_first() -> None:
    import numpy as np

    from service.similarity.service import RankingCache

    cache = RankingCache()
    for name in ("a", "b", "c"):
        cache.put((name,), ([name], np.zeros(1), None), capacity=2)
    assert cache.get(("a",)) is None  # evicted
    assert cache.get(("b",)) is not None  # and now the most recently used
    cache.put(("d",), (["d"], np.zeros(1), None), capacity=2)
    assert cache.get(("c",)) is None and cache.get(("b",)) is not None


def test_a_scan_unlike_anything_labelled_gets_no_pattern_suggestion(
    client: TestClient, auth: Auth, worker, meshes: dict[str, Path]
) -> None:  # type: ignore[no-untyped-def]
    from tests.support.real_data import DEMOSTHENES

    labelled = {"patterns": ["egg-and-dart"], "motifs": ["egg"], "style": "regency"}
    for name in ("egg-a", "egg-b"):
        _object(client, auth, f"ACC-{name}", _analysed_scan(client, auth, meshes[name]), **labelled)
    # a bust among egg-and-dart mouldings: its nearest labelled scans agree with each other,
    # but none is near it (docs/retrieval.md: the novelty distance)
    bust = _analysed_scan(client, auth, DEMOSTHENES)
    target = _object(client, auth, "ACC-bust", bust)
    facets = {s["facet"] for s in client.get(f"/objects/{target}/suggestions").json()}
    assert not facets & {"patterns", "motifs", "style"}
